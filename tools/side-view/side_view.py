# Side views (camera on +x, looking along -x: picture axes z across, y up) of eval page GLBs.
import base64, io, re, sys
import numpy as np, trimesh
from PIL import Image, ImageDraw
def glbs(path):
    s = open(path).read()
    return [base64.b64decode(m) for m in re.findall(r'data:model/gltf-binary;base64,([A-Za-z0-9+/=]+)', s)]
def load(b):
    m = trimesh.load(io.BytesIO(b), file_type='glb', force='mesh')
    return m
def draw(mesh, axis, size=160, box=None):
    v = mesh.vertices; f = mesh.faces
    if box is None:
        lo, hi = v.min(0), v.max(0)
    else: lo, hi = box
    c = (lo + hi) / 2; s = (hi - lo).max() * 1.1
    # axis: 'front' -> (x, y), depth z ; 'side' -> (z, y), depth -x
    if axis == 'front': u, w, d = v[:, 0], v[:, 1], v[:, 2]; cu = c[0]
    else: u, w, d = -v[:, 2], v[:, 1], v[:, 0]; cu = -c[2]
    px = (u - cu) / s * size + size / 2; py = size / 2 - (w - c[1]) / s * size
    img = Image.new('RGB', (size, size), (235, 235, 240)); dr = ImageDraw.Draw(img)
    n = mesh.face_normals
    view = np.array([0, 0, 1.0]) if axis == 'front' else np.array([1.0, 0, 0])
    light = np.array([0.4, 0.8, 0.45]); light /= np.linalg.norm(light)
    order = np.argsort(d[f].mean(1))
    for i in order:
        t = f[i]; sh = 0.35 + 0.65 * abs(float(n[i] @ light))
        col = (int(60 * sh), int(150 * sh), int(70 * sh))
        dr.polygon([(px[j], py[j]) for j in t], fill=col)
    return img
new = glbs(sys.argv[1]); old = glbs(sys.argv[2]); out = sys.argv[3]
per = 7; seeds = len(new) // per
rows = []
for k in range(seeds):
    t = load(new[k * per]); o = load(old[k * per + 6]); nw = load(new[k * per + 6])
    box = (np.minimum.reduce([m.vertices.min(0) for m in (t, o, nw)]), np.maximum.reduce([m.vertices.max(0) for m in (t, o, nw)]))
    cells = [draw(m, a, box=box) for a in ('front', 'side') for m in (t, o, nw)]
    row = Image.new('RGB', (160 * 6, 160), 'white')
    for i, c in enumerate(cells): row.paste(c, (160 * i, 0))
    rows.append(row)
img = Image.new('RGB', (160 * 6, 160 * seeds), 'white')
for i, r in enumerate(rows): img.paste(r, (0, 160 * i))
img.save(out)
