"""The Warp candidate of benchmarks/hash_grid_backends.py, run in its own environment (warp-lang
is not in the lock): the forward and an explicit table-gradient kernel, timed on request."""
import json
import sys
import time

import numpy as np
import warp as wp

d = sys.argv[1]
wp.config.quiet, wp.config.kernel_cache_dir = True, d + "/warpcache"  # cold: count the compile
t0 = time.perf_counter()
wp.init()
P1, P2 = wp.constant(wp.uint32(2654435761)), wp.constant(wp.uint32(805459861))

@wp.func
def axis(v: float, r: int, bit: int):  # node index and weight of one corner along one axis
    x = (wp.clamp(v, -1.0, 1.0) + 1.0) * (0.5 * float(r))
    lo = wp.min(wp.floor(x), float(r - 1))  # the far face stays in the last cell
    return int(lo) + bit, wp.where(bit == 1, x - lo, 1.0 - (x - lo))

@wp.func
def corner(q: wp.vec3, r: int, dense: int, mask: int, c: int):  # c: x slowest, z fastest
    ix, wx = axis(q[0], r, (c >> 2) & 1)
    iy, wy = axis(q[1], r, (c >> 1) & 1)
    iz, wz = axis(q[2], r, c & 1)
    row = ix + (r + 1) * (iy + (r + 1) * iz)
    if dense == 0:
        row = int((wp.uint32(ix) ^ (wp.uint32(iy) * P1) ^ (wp.uint32(iz) * P2)) & wp.uint32(mask))
    return row, (wx * wy) * wz

@wp.kernel
def encode(p: wp.array(dtype=wp.vec3), table: wp.array2d(dtype=float), res: wp.array(dtype=int),
           dense: wp.array(dtype=int), mask: int, out: wp.array2d(dtype=float)):
    i, lev = wp.tid()
    base = lev * (mask + 1)
    f0 = 0.0
    f1 = 0.0
    for c in range(8):
        row, w = corner(p[i], res[lev], dense[lev], mask, c)
        f0 += w * table[base + row, 0]
        f1 += w * table[base + row, 1]
    out[i, 2 * lev] = f0
    out[i, 2 * lev + 1] = f1

@wp.kernel
def table_grad(p: wp.array(dtype=wp.vec3), g: wp.array2d(dtype=float), res: wp.array(dtype=int),
               dense: wp.array(dtype=int), mask: int, grad: wp.array2d(dtype=float)):
    i, lev = wp.tid()
    base = lev * (mask + 1)
    for c in range(8):
        row, w = corner(p[i], res[lev], dense[lev], mask, c)
        wp.atomic_add(grad, base + row, 0, w * g[i, 2 * lev])
        wp.atomic_add(grad, base + row, 1, w * g[i, 2 * lev + 1])

arr = {k: np.load(f"{d}/{k}.npy") for k in ("p", "table", "g", "res", "dense")}
p, g = wp.array(arr["p"], dtype=wp.vec3), wp.array(arr["g"], dtype=float)
table = wp.array(arr["table"], dtype=float)
res, dense = wp.array(arr["res"].astype(np.int32)), wp.array(arr["dense"].astype(np.int32))
mask, dim = int(arr["table"].shape[0] // len(arr["res"])) - 1, (len(arr["p"]), len(arr["res"]))
out, grad = wp.zeros(arr["g"].shape, dtype=float), wp.zeros(arr["table"].shape, dtype=float)

def fwd():
    wp.launch(encode, dim=dim, inputs=[p, table, res, dense, mask, out])

def step():
    fwd()
    grad.zero_()
    wp.launch(table_grad, dim=dim, inputs=[p, g, res, dense, mask, grad])

step()
np.save(f"{d}/out.npy", out.numpy()), np.save(f"{d}/grad.npy", grad.numpy())
print(json.dumps({"first_s": time.perf_counter() - t0}), flush=True)
for line in sys.stdin:  # "fwd|step CALLS" -> {"wall": s, "cpu": s}
    kind, calls = line.split()
    w0, c0 = time.perf_counter(), time.process_time()
    for _ in range(int(calls)):
        (fwd if kind == "fwd" else step)()
    print(json.dumps({"wall": time.perf_counter() - w0, "cpu": time.process_time() - c0}),
          flush=True)
