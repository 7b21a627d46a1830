"""Where the CUDA step time goes at N = 6400: graphs of 200 steps with / without the conditional
rebuild node, and the list build alone."""
import time, warp as wp, warplane as wl
from warplane import _warp
_warp.init()
p = wl.Params(L=80.0, V0=4.0, ax=5.0, friction_ratio=0.5, init_steps=0)
sim = wl.Simulation(p, device="cuda:0", seed=0).run(2000)
def timed(graph, reps=100, B=200):
    wp.capture_launch(graph); wp.synchronize()
    t = time.perf_counter()
    for _ in range(reps): wp.capture_launch(graph)
    wp.synchronize(); return (time.perf_counter() - t) / (reps * B) * 1e6
cmds = sim.engine._cmds()
with wp.ScopedCapture(device="cuda:0") as cap:
    for s in range(200): cmds[s % 2].launch()
print("step kernels only (no rebuild check)  us/step", timed(cap.graph))
with wp.ScopedCapture(device="cuda:0") as cap2:
    for s in range(200):
        wp.capture_if(sim.engine._rebuild, on_true=lambda: None)
        cmds[s % 2].launch()
print("empty conditional + step               us/step", timed(cap2.graph))
nl = sim.engine._nlist
with wp.ScopedCapture(device="cuda:0") as cap3:
    for s in range(200): nl.launch_build(sim.engine._x[0], sim.engine._rebuild, sim.engine._status)
print("cell-list build (zero+bin+list+clear) us/build", timed(cap3.graph))
for k in (1, 2, 4, 8):
    print(f"full graph, rebuild check every {k} steps us/step", timed(sim.engine._graph(k)))
print("blocks redone (a step longer than MAX_MOVE)", sim.unsafe_blocks)
