"""A calibration candidate of env1: texture panels (posters, shelves, pictures) set into every
plain wall side so that no plain stretch is longer than MAX_PLAIN metres, textured corridor end
walls, and wooden sides on the library desk and studio island (docs/worlds.md, "What was
tried on env1").

Usage: python3 scripts/panel_walls.py configs/worlds/env1.toml OUT.toml MAX_PLAIN_M PANEL_WIDTH_M
Then: slamnav-sim episodes --world OUT.toml --out OUT.json
      slamnav-sim calibrate --world OUT.toml --set OUT.json
"""
import re, sys, math
src = open(sys.argv[1]).read()
MAX_PLAIN = float(sys.argv[3]); PANEL_W = float(sys.argv[4])
PLAIN = {"paint_white", "paint_grey", "paint_warm", "paint_corridor"}
KINDS = [("posters", None), ("books", None), ("posters", "[205, 210, 200]"), ("abstract", None),
         ("posters", "[150, 120, 90]"), ("posters", "[230, 224, 212]")]
END_WALLS = {((14.0, 4.3), (14.0, 5.8)): "panel_end_east", ((0.0, 5.8), (0.0, 4.3)): "panel_end_west"}
WOOD_BOXES = ["library_desk", "studio_island"]
used = []
def panel_surface():
    i = len(used); used.append(i); return f"panel_{i:02d}"
def runs(L, surface):
    """[(a, z, surface)] for one side: plain runs longer than MAX_PLAIN get panels."""
    if surface not in PLAIN or L <= MAX_PLAIN:
        return [(0.0, L, surface)]
    k = math.ceil((L - MAX_PLAIN) / (MAX_PLAIN + PANEL_W))  # panels needed
    gap = (L - k * PANEL_W) / (k + 1)
    out, x = [], 0.0
    for _ in range(k):
        out.append((x, x + gap, surface)); x += gap
        out.append((x, x + PANEL_W, panel_surface())); x += PANEL_W
    out.append((x, L, surface))
    return out
blocks = re.split(r'(?=^\[\[walls\]\]\n|^\[\[boxes\]\]\n)', src, flags=re.M)
pat = r'\[\[walls\]\]\nstart = \[([-\d.]+), ([-\d.]+)\]\nend = \[([-\d.]+), ([-\d.]+)\]\nsurface = "(\w+)"\n(back_surface = "(\w+)"\n)?'
res = []
for b in blocks:
    if b.startswith("[[boxes]]"):
        for name in WOOD_BOXES:
            if f'name = "{name}"' in b:
                b = b.replace('surface = "laminate_plain"', 'surface = "walnut"')
        res.append(b); continue
    m = re.match(pat, b)
    if not m:
        res.append(b); continue
    s = (float(m[1]), float(m[2])); e = (float(m[3]), float(m[4])); front = m[5]; back = m[7] or m[5]
    rest = b[m.end():]
    if (s, e) in END_WALLS:
        front = END_WALLS[(s, e)]
        used.append(front)
        res.append(f'[[walls]]\nstart = [{m[1]}, {m[2]}]\nend = [{m[3]}, {m[4]}]\nsurface = "{front}"\n' + (f'back_surface = "{m[7]}"\n' if m[7] else "") + rest)
        continue
    L = math.dist(s, e)
    fr, br = runs(L, front), runs(L, back)
    cuts = sorted({0.0, L, *[x for r in fr + br for x in r[:2]]})
    ux, uy = (e[0]-s[0])/L, (e[1]-s[1])/L
    pieces = []
    for a, z in zip(cuts, cuts[1:]):
        if z - a < 1e-6: continue
        mid = (a + z) / 2
        f = next(r[2] for r in fr if r[0] <= mid <= r[1]); bk = next(r[2] for r in br if r[0] <= mid <= r[1])
        p = (round(s[0]+ux*a, 3), round(s[1]+uy*a, 3)); q = (round(s[0]+ux*z, 3), round(s[1]+uy*z, 3))
        t = f'[[walls]]\nstart = [{p[0]}, {p[1]}]\nend = [{q[0]}, {q[1]}]\nsurface = "{f}"\n'
        if bk != f: t += f'back_surface = "{bk}"\n'
        pieces.append(t)
    res.append("\n".join(pieces) + rest)
text = "".join(res)
surfs = f"\n# Calibration (world version 2, docs/worlds.md): framed posters, shelves and pictures set\n# into the plain walls, so that no plain stretch of wall is longer than {MAX_PLAIN} m.\n"
for i, name in enumerate(n if isinstance(n, str) else f"panel_{n:02d}" for n in used):
    kind, colour = KINDS[i % len(KINDS)]
    surfs += f'[surfaces.{name}]\nkind = "{kind}"\nseed = {300 + i}\nscale_m = {max(PANEL_W, 1.0)}\n' + (f"colour = {colour}\n" if colour else "") + "\n"
text = text.replace("# ---------------------------------------------------------------- outer walls", surfs + "# ---------------------------------------------------------------- outer walls", 1)
text = text.replace('name = "env1"\n', 'name = "env1"\nversion = 2\n', 1)
open(sys.argv[2], 'w').write(text)
print(len(used), "panels")
