//! Reading what the firmware simulator writes (see `firmware-sim`): `PG3F`,
//! then records of a 4-byte tag, a little-endian u32 length and a payload —
//! `TOKS` (a token stream's text), `GRPH` (the reconstructed graph,
//! postcard), `FBUF` (128×128 Rgb565, little-endian) and `STAT` (`key=value`
//! lines).

use std::path::Path;

use anyhow::{bail, Context, Result};
use procgen3d_core::graph::ProcGraph;

/// Side of the firmware's framebuffer.
pub const FRAME_SIDE: u32 = 128;

/// The firmware's output, parsed.
#[derive(Clone, Debug)]
pub struct FirmwareOutput {
    /// Token streams of the embedded graphs, in order.
    pub streams: Vec<String>,
    /// The reconstructed graph.
    pub graph: Box<ProcGraph>,
    /// Rgb565 pixels, row-major.
    pub frame: Vec<u16>,
    /// Figures, in order.
    pub stats: Vec<(String, String)>,
}

impl FirmwareOutput {
    /// A figure by name.
    pub fn stat(&self, key: &str) -> Option<&str> {
        self.stats.iter().find(|(k, _)| k == key).map(|(_, v)| v.as_str())
    }

    /// The frame as 8-bit RGB (each channel's high bits replicated low).
    pub fn frame_rgb(&self) -> Vec<[u8; 3]> {
        self.frame
            .iter()
            .map(|&p| {
                let (r, g, b) = ((p >> 11) as u8 & 31, (p >> 5) as u8 & 63, p as u8 & 31);
                [(r << 3) | (r >> 2), (g << 2) | (g >> 4), (b << 3) | (b >> 2)]
            })
            .collect()
    }
}

/// Parses the firmware's standard output; `name` names it in errors.
pub fn parse(bytes: &[u8], name: &str) -> Result<FirmwareOutput> {
    let Some(mut rest) = bytes.strip_prefix(b"PG3F") else {
        bail!("{name}: not firmware output (no PG3F magic)");
    };
    let (mut streams, mut graph, mut frame, mut stats) = (Vec::new(), None, None, Vec::new());
    while !rest.is_empty() {
        if rest.len() < 8 {
            bail!("{name}: truncated record header");
        }
        let (tag, len) = (
            &rest[..4],
            u32::from_le_bytes([rest[4], rest[5], rest[6], rest[7]]) as usize,
        );
        let payload = rest
            .get(8..8 + len)
            .with_context(|| format!("{name}: record {} truncated", String::from_utf8_lossy(tag)))?;
        match tag {
            b"TOKS" => streams.push(String::from_utf8(payload.to_vec()).context("token text is not UTF-8")?),
            b"GRPH" => {
                graph = Some(crate::graph_io::graph_from_postcard(payload).with_context(|| format!("{name}: graph"))?)
            }
            b"FBUF" => {
                if len != (FRAME_SIDE * FRAME_SIDE * 2) as usize {
                    bail!("{name}: framebuffer of {len} bytes");
                }
                frame = Some(
                    payload
                        .chunks_exact(2)
                        .map(|c| u16::from_le_bytes([c[0], c[1]]))
                        .collect(),
                );
            }
            b"STAT" => {
                let text = std::str::from_utf8(payload).context("figures are not UTF-8")?;
                for line in text.lines() {
                    if let Some((k, v)) = line.split_once('=') {
                        stats.push((k.to_string(), v.to_string()));
                    }
                }
            }
            other => bail!("{name}: unknown record {}", String::from_utf8_lossy(other)),
        }
        rest = &rest[8 + len..];
    }
    Ok(FirmwareOutput {
        streams,
        graph: graph.with_context(|| format!("{name}: no graph record"))?,
        frame: frame.with_context(|| format!("{name}: no framebuffer record"))?,
        stats,
    })
}

/// `procgen3d firmware-out`: the graph as JSON and the frame as a PNG.
pub fn convert(input: &Path, graph_out: Option<&Path>, png_out: Option<&Path>) -> Result<FirmwareOutput> {
    let bytes = std::fs::read(input).with_context(|| format!("{}: cannot read", input.display()))?;
    let parsed = parse(&bytes, &input.display().to_string())?;
    if let Some(p) = graph_out {
        crate::graph_io::write_graph(p, &crate::graph_io::GraphFile::new(parsed.graph.clone()))?;
    }
    if let Some(p) = png_out {
        crate::imageio::write_rgb(p, FRAME_SIDE, FRAME_SIDE, &parsed.frame_rgb())?;
    }
    Ok(parsed)
}
