"""Probe: can HashGrid.build live inside a conditional CUDA-graph node?"""
import numpy as np, warp as wp
wp.init()
dev = "cuda:0"
n = 6400
pts = wp.array(np.random.rand(n, 3).astype(np.float32) * [80, 80, 0], dtype=wp.vec3, device=dev)
grid = wp.HashGrid(52, 52, 1, device=dev)
grid.reserve(n)
grid.build(pts, 80 / 52)
flag = wp.ones(1, dtype=int, device=dev)

def body():
    grid.build(pts, 80 / 52)

for mode in ("plain", "child-graph", "callable"):
    try:
        if mode == "plain":
            with wp.ScopedCapture(device=dev) as cap:
                grid.build(pts, 80 / 52)
        elif mode == "child-graph":
            with wp.ScopedCapture(device=dev) as c2:
                grid.build(pts, 80 / 52)
            with wp.ScopedCapture(device=dev) as cap:
                wp.capture_if(flag, on_true=c2.graph)
        else:
            with wp.ScopedCapture(device=dev) as cap:
                wp.capture_if(flag, on_true=body)
        wp.capture_launch(cap.graph)
        wp.synchronize()
        print(mode, "OK")
    except Exception as e:
        print(mode, "FAILED", type(e).__name__, str(e)[:200])
