#!/usr/bin/python3
"""What a frame of the Python renderers holds, against what their memory budget counts.

Each configuration renders four frames in a fresh interpreter, as a viewer's loop does (the
previous frame held while the next renders; directions that blend and switch slab sets), at two
sizes; the slope of the peak resident set between them is the bytes a pixel one frame costs. The
count is the one `render()` refuses with (render/FrameMemory.h), read from a refusal under a
budget too small for any frame. Prints one line per configuration: measured and counted.

    PYTHONPATH=build/python_bindings /usr/bin/python3 benchmarks/frame_memory.py ASSET.vdb [2048 4096]
"""
import re
import subprocess
import sys

CONFIGS = {
    "reference": "vdbslab.ReferenceRenderer(a, memory_budget_gib=BUDGET)",
    "slab": "vdbslab.SlabRenderer(a, compositor='cpu', memory_budget_gib=BUDGET)",
    "slab, 2 exact layers": "vdbslab.SlabRenderer(a, compositor='cpu', exact_layers=2, memory_budget_gib=BUDGET)",
    "slab, 4-frame fade": "vdbslab.SlabRenderer(a, compositor='cpu', switch_fade_frames=4, memory_budget_gib=BUDGET)",
}

LOOP = """
import resource, sys, vdbslab
a = vdbslab.Asset.open(sys.argv[1])
n = int(sys.argv[2])
r = {make}
v = a.default_view()
out = None
try:
    for d in [(1.0, 1.0, 0.0), (0.0, 1.0, 0.2), (1.0, 0.1, 0.1), (1.0, 1.0, 0.0)]:
        out = r.render(vdbslab.Camera(v["eye"], direction=d, up=(0, 0, 1), width=n, height=n), depth=True)
except vdbslab.ResourceError as e:
    print(e)
    sys.exit(0)
print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024)
"""


def run(make, asset, n, budget):
    code = LOOP.format(make=make.replace("BUDGET", budget))
    out = subprocess.run([sys.executable, "-c", code, asset, str(n)], capture_output=True, text=True, check=True)
    return out.stdout.strip()


def main():
    asset = sys.argv[1]
    small, large = (int(s) for s in sys.argv[2:4]) if len(sys.argv) >= 4 else (2048, 4096)
    pixels = large * large - small * small
    for name, make in CONFIGS.items():
        peaks = [int(run(make, asset, n, "100")) for n in (small, large)]
        refusal = run(make, asset, small, "1e-6")
        counted = re.search(r"\((\d+) bytes a pixel", refusal)
        print(f"{name}: {(peaks[1] - peaks[0]) / pixels:.1f} bytes a pixel measured, "
              f"{counted.group(1) if counted else '?'} counted ({small}^2 to {large}^2)")


if __name__ == "__main__":
    main()
