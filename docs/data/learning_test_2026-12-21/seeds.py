"""Spread of the Car-Flag learning test's statistics over many seeds (4 vmapped at a time)."""
import sys, json, time
import jax, numpy as np
import cosil_jax as cj
from tests.test_learning import SMALL, random_policy
overrides = dict(SMALL)
for a in sys.argv[2:]:
    k, v = a.split("="); overrides[k] = type(SMALL.get(k, 0))(v) if k in SMALL else float(v)
cfg = cj.load_config("configs/car_flag/cosil.yaml", overrides)
train = jax.jit(jax.vmap(cj.make_train(cfg)))
n = int(sys.argv[1])
keys = jax.random.split(jax.random.PRNGKey(12345), n)
rows = []
for i in range(0, n, 4):
    t = time.time()
    out = jax.device_get(train(keys[i:i+4]))
    for j in range(4):
        rows.append({"success": out.metrics["eval/success"][j].tolist(), "return": out.metrics["eval/return"][j].tolist(),
                     "D": float(out.metrics["train/divergence"][j, -1])})
        print(json.dumps(rows[-1]), flush=True)
    print("batch", i, time.time() - t, flush=True)
