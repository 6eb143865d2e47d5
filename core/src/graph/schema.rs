//! Category schemas: which attributes a vertex and an edge carry, in token
//! order, and the class lists of the categorical ones (DESIGN §3).
//!
//! | category | vertex attributes | edge attributes | tokens per edge |
//! |---|---|---|---|
//! | cactus | x y z radius | — | 8 |
//! | tree, leafy tree, pine | x y z | — | 6 |
//! | bridge | x y z semantic type | force sign, semantic type, CEM type | 11 |

use serde::{Deserialize, Serialize};

use crate::tokens::Order;

/// Object category. Leafy trees share the tree schema: foliage is added by the
/// asset decoder, not by the graph.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub enum Category {
    /// Columnar, globular and prickly-pear cacti; vertices carry a radius.
    Cactus,
    /// Bare broadleaf trees.
    Tree,
    /// Broadleaf trees with foliage (same graphs as [`Category::Tree`]).
    LeafyTree,
    /// Conifers: straight trunk with whorls of branches.
    Pine,
    /// Bridges from Combinatorial Equilibrium Modelling.
    Bridge,
}

impl Category {
    /// Every category, in a fixed order.
    pub const ALL: [Category; 5] = [
        Category::Cactus,
        Category::Tree,
        Category::LeafyTree,
        Category::Pine,
        Category::Bridge,
    ];

    /// The name used in files and on the command line.
    pub const fn name(self) -> &'static str {
        match self {
            Category::Cactus => "cactus",
            Category::Tree => "tree",
            Category::LeafyTree => "leafy_tree",
            Category::Pine => "pine",
            Category::Bridge => "bridge",
        }
    }

    /// Parses [`Category::name`]; `leafy-tree` is accepted too.
    pub fn from_name(name: &str) -> Option<Category> {
        match name {
            "cactus" => Some(Category::Cactus),
            "tree" => Some(Category::Tree),
            "leafy_tree" | "leafy-tree" => Some(Category::LeafyTree),
            "pine" => Some(Category::Pine),
            "bridge" => Some(Category::Bridge),
            _ => None,
        }
    }

    /// The category whose model serves this one: bare and leafy trees share
    /// one model (the same graphs, pictured with or without foliage).
    pub const fn model_family(self) -> Category {
        match self {
            Category::LeafyTree => Category::Tree,
            c => c,
        }
    }

    /// The attribute schema of this category.
    pub const fn schema(self) -> &'static Schema {
        match self {
            Category::Cactus => &CACTUS,
            Category::Tree | Category::LeafyTree | Category::Pine => &PLANT,
            Category::Bridge => &BRIDGE,
        }
    }

    /// The traversal order the paper uses: DFS for plants, BFS for bridges.
    pub const fn default_order(self) -> Order {
        match self {
            Category::Bridge => Order::Bfs,
            _ => Order::Dfs,
        }
    }

    /// Whether the category is a plant (rooted at its lowest vertex).
    pub const fn is_plant(self) -> bool {
        !matches!(self, Category::Bridge)
    }
}

/// One attribute of a vertex or an edge.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Attr {
    /// Position x, quantised over [-1, 1].
    X,
    /// Position y (up), quantised over [-1, 1].
    Y,
    /// Position z, quantised over [-1, 1].
    Z,
    /// Vertex radius, quantised over [0, `Schema::radius_max`].
    Radius,
    /// Semantic type of a bridge vertex ([`NodeType`]).
    NodeType,
    /// Sign of an edge's force ([`ForceSign`]).
    ForceSign,
    /// Semantic type of a bridge member ([`EdgeType`]).
    EdgeType,
    /// CEM role of an edge ([`CemType`]).
    CemType,
}

impl Attr {
    /// Number of classes of a categorical attribute; `None` for continuous ones.
    pub const fn classes(self) -> Option<u8> {
        match self {
            Attr::X | Attr::Y | Attr::Z | Attr::Radius => None,
            Attr::NodeType => Some(NodeType::COUNT),
            Attr::ForceSign => Some(2),
            Attr::EdgeType => Some(EdgeType::COUNT),
            Attr::CemType => Some(2),
        }
    }
}

/// Attribute layout of one category.
#[derive(Debug, PartialEq)]
pub struct Schema {
    /// Vertex attributes in token order.
    pub node_attrs: &'static [Attr],
    /// Edge attributes in token order.
    pub edge_attrs: &'static [Attr],
    /// Upper end of the radius quantisation range (normalised units); 0 when
    /// vertices carry no radius token.
    pub radius_max: f32,
}

impl Schema {
    /// Tokens per edge, `p` in the paper: two vertices and the edge attributes.
    pub const fn tokens_per_edge(&self) -> usize {
        2 * self.node_attrs.len() + self.edge_attrs.len()
    }

    /// The attribute carried by slot `slot` of an edge token, `None` past `p`.
    pub fn slot_attr(&self, slot: usize) -> Option<Attr> {
        let n = self.node_attrs.len();
        if slot < 2 * n {
            Some(self.node_attrs[slot % n])
        } else {
            self.edge_attrs.get(slot - 2 * n).copied()
        }
    }

    /// Largest class count of any categorical slot (0 when there is none):
    /// the width of the categorical token range `[128, 128 + n)`.
    pub fn categorical_width(&self) -> u8 {
        let mut w = 0;
        for a in self.node_attrs.iter().chain(self.edge_attrs.iter()) {
            if let Some(c) = a.classes() {
                if c > w {
                    w = c;
                }
            }
        }
        w
    }

    /// Whether vertices carry a radius token.
    pub fn has_radius(&self) -> bool {
        self.node_attrs.contains(&Attr::Radius)
    }

    /// Whether vertices carry a semantic-type token.
    pub fn has_node_type(&self) -> bool {
        self.node_attrs.contains(&Attr::NodeType)
    }

    /// Whether edges carry attribute tokens.
    pub fn has_edge_attrs(&self) -> bool {
        !self.edge_attrs.is_empty()
    }
}

static CACTUS: Schema = Schema {
    node_attrs: &[Attr::X, Attr::Y, Attr::Z, Attr::Radius],
    edge_attrs: &[],
    // A barrel cactus is nearly as wide as it is tall; after image-aligned
    // normalisation its radius stays below 1.
    radius_max: 1.0,
};

static PLANT: Schema = Schema {
    node_attrs: &[Attr::X, Attr::Y, Attr::Z],
    edge_attrs: &[],
    radius_max: 0.0,
};

static BRIDGE: Schema = Schema {
    node_attrs: &[Attr::X, Attr::Y, Attr::Z, Attr::NodeType],
    edge_attrs: &[Attr::ForceSign, Attr::EdgeType, Attr::CemType],
    radius_max: 0.0,
};

/// Declares a categorical attribute: a `u8`-valued class list with names.
macro_rules! classes {
    ($(#[$doc:meta])* $name:ident { $($(#[$vdoc:meta])* $var:ident = $text:literal,)+ }) => {
        $(#[$doc])*
        #[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
        #[repr(u8)]
        pub enum $name { $($(#[$vdoc])* $var,)+ }

        impl $name {
            /// Every class, in class-index order.
            pub const ALL: &'static [$name] = &[$($name::$var,)+];
            /// Number of classes.
            pub const COUNT: u8 = Self::ALL.len() as u8;

            /// The name used in graph JSON.
            pub const fn name(self) -> &'static str {
                match self { $($name::$var => $text,)+ }
            }

            /// Parses [`Self::name`].
            pub fn from_name(name: &str) -> Option<Self> {
                match name { $($text => Some($name::$var),)+ _ => None }
            }

            /// The class with index `index`.
            pub fn from_index(index: u8) -> Option<Self> {
                Self::ALL.get(index as usize).copied()
            }
        }
    };
}

classes! {
    /// Semantic type of a bridge vertex.
    NodeType {
        /// A joint of the deck girders.
        Deck = "deck",
        /// A deck support on a pier or abutment.
        Bearing = "bearing",
        /// An end support in the ground.
        Abutment = "abutment",
        /// A joint of a pier.
        Pier = "pier",
        /// A joint of a pylon or tower.
        Pylon = "pylon",
        /// The top of a pylon, where cables meet.
        PylonTop = "pylon_top",
        /// A joint of an arch rib.
        Arch = "arch",
        /// A joint of a main (suspension) cable.
        MainCable = "main_cable",
        /// A cable anchorage in the ground.
        Anchor = "anchor",
        /// A joint of a truss chord above or below the deck.
        Truss = "truss",
    }
}

impl NodeType {
    /// Whether a vertex of this type rests on the ground: the roots of the BFS
    /// order are chosen among these.
    pub const fn is_support(self) -> bool {
        matches!(self, NodeType::Bearing | NodeType::Abutment | NodeType::Anchor)
    }
}

classes! {
    /// Semantic type of a bridge member.
    EdgeType {
        /// Longitudinal deck girder.
        DeckGirder = "deck_girder",
        /// Transverse beam joining the two girders.
        Crossbeam = "crossbeam",
        /// Pier column.
        PierColumn = "pier",
        /// Pylon leg.
        PylonLeg = "pylon",
        /// Transverse beam between pylon legs.
        PylonBeam = "pylon_beam",
        /// Arch rib segment.
        ArchRib = "arch_rib",
        /// Main suspension cable segment.
        MainCable = "main_cable",
        /// Vertical hanger from cable or arch to the deck.
        Hanger = "hanger",
        /// Inclined stay cable of a cable-stayed bridge.
        Stay = "stay",
        /// Column between an arch below the deck and the deck.
        Strut = "strut",
        /// Truss top or bottom chord.
        TrussChord = "truss_chord",
        /// Truss diagonal.
        TrussDiagonal = "truss_diagonal",
        /// Truss vertical post.
        TrussVertical = "truss_vertical",
        /// Transverse or lateral bracing.
        Bracing = "bracing",
    }
}

impl EdgeType {
    /// Whether a member of this type may carry a force of sign `force` in
    /// CEM role `cem`: the combinations the bridge generator builds (deck
    /// girders, piers, pylons, arch ribs and struts push; cables, hangers,
    /// stays and truss web members pull; piers and pylons are trails;
    /// crossbeams, hangers, stays, struts, truss webs and bracing are
    /// deviation edges). A test holds every generated member to it, and the
    /// grammar holds every decoded one.
    pub const fn admits(self, force: ForceSign, cem: CemType) -> bool {
        use CemType::{Deviation, Trail};
        use ForceSign::{Compression, Tension};
        let force_ok = match self {
            EdgeType::DeckGirder | EdgeType::PierColumn | EdgeType::PylonLeg | EdgeType::ArchRib | EdgeType::Strut => {
                matches!(force, Compression)
            }
            EdgeType::MainCable
            | EdgeType::Hanger
            | EdgeType::Stay
            | EdgeType::TrussDiagonal
            | EdgeType::TrussVertical => matches!(force, Tension),
            EdgeType::Crossbeam | EdgeType::PylonBeam | EdgeType::TrussChord | EdgeType::Bracing => true,
        };
        let cem_ok = match self {
            EdgeType::PierColumn | EdgeType::PylonLeg => matches!(cem, Trail),
            EdgeType::Crossbeam
            | EdgeType::PylonBeam
            | EdgeType::Hanger
            | EdgeType::Stay
            | EdgeType::Strut
            | EdgeType::TrussDiagonal
            | EdgeType::TrussVertical
            | EdgeType::Bracing => matches!(cem, Deviation),
            EdgeType::DeckGirder | EdgeType::ArchRib | EdgeType::MainCable | EdgeType::TrussChord => true,
        };
        force_ok && cem_ok
    }

    /// [`EdgeType::admits`] on stored class indices (a graph edge's, or a
    /// token's class): false where any is out of range.
    pub fn admits_classes(kind: u8, force: u8, cem: u8) -> bool {
        match (
            EdgeType::from_index(kind),
            ForceSign::from_index(force),
            CemType::from_index(cem),
        ) {
            (Some(kind), Some(force), Some(cem)) => kind.admits(force, cem),
            _ => false,
        }
    }
}

classes! {
    /// Sign of the axial force of a member in the solved form.
    ForceSign {
        /// Pulled (positive force).
        Tension = "tension",
        /// Pushed (negative force).
        Compression = "compression",
    }
}

classes! {
    /// Role of an edge in Combinatorial Equilibrium Modelling.
    CemType {
        /// A trail edge (carries loads to a support).
        Trail = "trail",
        /// A deviation edge (joins trails).
        Deviation = "deviation",
    }
}
