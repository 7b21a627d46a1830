import warplane as wl
p = wl.Params(L=80.0, V0=10.0, init_steps=0)
e = wl.Ensemble([p] * 64, seeds=list(range(64)), device="cuda:0", precision="float32", step_path="blocks")
e.run(2200)
