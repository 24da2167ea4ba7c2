"""split outcome label folders into train / validation by plant seed modulus"""
import json, pathlib, sys
src, dst, mod = sys.argv[1].split(":"), pathlib.Path(sys.argv[2]), int(sys.argv[3])
recs = {}
for d in src:
  for f in sorted(pathlib.Path(d).rglob("outcomes_*.jsonl")):
    for line in f.read_text().splitlines():
      try: r = json.loads(line)
      except json.JSONDecodeError: continue
      recs.setdefault(r["plant"], line)
for part in ("train", "val"):
  (dst / part).mkdir(parents=True, exist_ok=True)
  sel = [l for p, l in sorted(recs.items()) if (p % mod == 0) == (part == "val")]
  (dst / part / "outcomes_0of1.jsonl").write_text("".join(l + "\n" for l in sel))
  print(part, len(sel))
