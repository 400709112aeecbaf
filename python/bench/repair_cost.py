"""Benchmark (not a test): what `--repair fix` adds to meshing a 50,000-face model. Writes a unit
cube's surface as 6 x 65 x 65 squares (50,700 triangles) twice, closed and with one square's two
triangles missing (a hole of 4 boundary edges), and meshes each with `softgait-author tetra`,
alternating, timing the wall clock around the command. Prints each run and the medians' difference
(docs/performance.md, Authoring the shipped robot).

    /usr/bin/python3 python/bench/repair_cost.py build/tools/softgait-author
"""
import argparse
import statistics
import subprocess
import tempfile
import time
from pathlib import Path


def cube(n):
    index, vertices, faces = {}, [], []

    def vertex(p):
        key = tuple(round(c, 9) for c in p)
        if key not in index:
            index[key] = len(vertices)
            vertices.append(key)
        return index[key]

    for axis in range(3):
        for side in (0, 1):
            for i in range(n):
                for j in range(n):
                    def at(a, b):
                        p = [0.0, 0.0, 0.0]
                        p[axis], p[(axis + 1) % 3], p[(axis + 2) % 3] = side, a / n, b / n
                        return vertex(p)
                    q = [at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1)]
                    for t in ((q[0], q[1], q[2]), (q[0], q[2], q[3])):
                        faces.append(t[::-1] if side == 0 else t)
    return vertices, faces


def write_obj(path, vertices, faces):
    with open(path, "w") as f:
        f.writelines("v %r %r %r\n" % v for v in vertices)
        f.writelines("f %d %d %d\n" % (a + 1, b + 1, c + 1) for a, b, c in faces)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("author")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    vertices, faces = cube(65)
    times = {"closed": [], "holed": []}
    with tempfile.TemporaryDirectory() as tmp:
        write_obj(Path(tmp) / "closed.obj", vertices, faces)
        write_obj(Path(tmp) / "holed.obj", vertices, faces[:1000] + faces[1002:])
        for _ in range(args.repeat):
            for model in ("closed", "holed"):
                out = Path(tmp) / (model + ".bundle")
                start = time.perf_counter()
                subprocess.run([args.author, "tetra", str(Path(tmp) / (model + ".obj")), "-o", str(out),
                                "--densities", "low=100,med=1000", "--no-previews"],
                               check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
                times[model].append(time.perf_counter() - start)
                print("%-6s %d faces  %.2f s" % (model, len(faces) - (model == "holed") * 2, times[model][-1]),
                      flush=True)
                subprocess.run(["rm", "-rf", str(out)], check=True)
    print("repair adds %.2f s (median holed - median closed)"
          % (statistics.median(times["holed"]) - statistics.median(times["closed"])))


if __name__ == "__main__":
    main()
