"""The same COSIL update in PyTorch and in cosil-jax, timed side by side.

    # once: a venv of its own with torch and this package (torch is not a dependency)
    python3 -m venv ../peer-venv && ../peer-venv/bin/pip install torch==2.13.0 -e .
    ../peer-venv/bin/python benchmarks/peer_update.py [--repeats 10] [--rnn gru lstm] [--threads 1 2]
    ../peer-venv/bin/python benchmarks/peer_update.py --sweep [--rnn gru] [--rounds 3]   # 4 seeds, 2 cores

Timings only mean something on a quiet machine: run nothing else beside it.

The peer is written from docs/method.md, COSIL and Settings, as the reference trainer computes it: obs encoder
FC(3, 32)+ReLU and action encoder FC(1, 8)+ReLU into a recurrent core (GRU or LSTM,
128), separate encoders for the actor and the critic, actor head MLP [128, 128] to the
tanh-Gaussian's mean and log-std, twin Q heads MLP [128, 128] on (h, a), a Polyak target
critic; one actor, critic and alpha Adam step on B=32 episodes padded to 161 rows (Car-Flag's
shapes). The loss is COSIL's (pre-tanh D): critic target r + gamma (1 - d) (min Qbar(h', a')
- alpha D(mu', pi(h'))), actor alpha D - min Q(h, a~), alpha (Dbar - D).

For each RNN and thread count the two updates are called alternately (one torch, one jax,
repeated), so that a slow spell of this shared host hits both alike, and the script
prints min and median milliseconds and the ratio peer / ours. Each thread count runs in
a process pinned to that many cores; torch also gets torch.set_num_threads(n).
"""
import argparse
import os
import subprocess
import sys
import time


def parse():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=10)
    parser.add_argument("--rnn", nargs="+", default=["gru", "lstm"], choices=["gru", "lstm"])
    parser.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--sweep", action="store_true",
                        help="a 4-seed sweep on 2 cores instead: the peer as two 1-thread processes side by side, "
                             "ours as 4 vmapped seeds and as two 1-thread processes of 2; per seed-update times, "
                             "rounds alternated")
    parser.add_argument("--rounds", type=int, default=3, help="--sweep: alternated rounds of each")
    parser.add_argument("--pinned", type=int, default=None, help=argparse.SUPPRESS)  # the child's cores
    parser.add_argument("--child", choices=["peer", "ours"], help=argparse.SUPPRESS)  # a sweep round's timing
    parser.add_argument("--core", type=int, default=None, help=argparse.SUPPRESS)  # a sweep child's one core
    parser.add_argument("--seeds", type=int, default=1, help=argparse.SUPPRESS)  # a sweep child's vmapped seeds
    return parser.parse_args()


B, T, OBS, ACT, HIDDEN = 32, 161, 3, 1, 128
GAMMA, TAU, LR, DBAR = 0.9, 0.005, 1e-3, 1.0


def torch_update(rnn: str, threads: int):
    """A zero-argument function doing one COSIL update in PyTorch on a fixed batch."""
    import torch
    from torch import nn

    torch.set_num_threads(threads)
    torch.manual_seed(0)

    class Encoder(nn.Module):
        def __init__(self):
            super().__init__()
            self.obs = nn.Linear(OBS, 32)
            self.act = nn.Linear(ACT, 8)
            self.core = (nn.GRU if rnn == "gru" else nn.LSTM)(40, HIDDEN)

        def forward(self, prev_action, obs):  # time-major [T, B, .]
            x = torch.cat([torch.relu(self.act(prev_action)), torch.relu(self.obs(obs))], -1)
            return self.core(x)[0]

    def mlp(inputs, out):
        return nn.Sequential(nn.Linear(inputs, 128), nn.ReLU(), nn.Linear(128, 128), nn.ReLU(), nn.Linear(128, out))

    class Actor(nn.Module):
        def __init__(self):
            super().__init__()
            self.encoder, self.head = Encoder(), mlp(HIDDEN, 2 * ACT)

        def forward(self, prev_action, obs):
            mean, log_std = self.head(self.encoder(prev_action, obs)).chunk(2, -1)
            return mean, log_std.clamp(-20, 2)

    class Critic(nn.Module):
        def __init__(self):
            super().__init__()
            self.encoder, self.q1, self.q2 = Encoder(), mlp(HIDDEN + ACT, 1), mlp(HIDDEN + ACT, 1)

        def hidden(self, prev_action, obs):
            return self.encoder(prev_action, obs)

        def q(self, h, action):
            x = torch.cat([h, action], -1)
            return self.q1(x)[..., 0], self.q2(x)[..., 0]

    actor, critic, target = Actor(), Critic(), Critic()
    target.load_state_dict(critic.state_dict())
    for p in target.parameters():
        p.requires_grad_(False)
    log_alpha = torch.zeros((), requires_grad=True)
    actor_opt = torch.optim.Adam(actor.parameters(), LR)
    critic_opt = torch.optim.Adam(critic.parameters(), LR)
    alpha_opt = torch.optim.Adam([log_alpha], LR)

    g = torch.Generator().manual_seed(0)
    obs = torch.randn(T, B, OBS, generator=g)
    action = torch.tanh(torch.randn(T, B, ACT, generator=g))
    prev_action = torch.cat([torch.zeros(1, B, ACT), action[:-1]])
    reward, terminal = torch.zeros(T, B), torch.zeros(T, B)
    expert = torch.ones(T, B, ACT)
    mask = torch.ones(T - 1, B)

    def sample(mean, log_std):
        eps = torch.randn_like(mean)
        u = mean + log_std.exp() * eps
        return torch.tanh(u)

    def update():
        alpha = log_alpha.exp()
        mean, log_std = actor(prev_action, obs)
        d = ((expert - mean) ** 2).mean(-1)  # pre-tanh D, [T, B]
        with torch.no_grad():
            h_target = target.hidden(prev_action, obs)
            next_action = sample(mean, log_std)
            q_next = torch.min(*target.q(h_target, next_action))
            y = reward[:-1] + GAMMA * (1 - terminal[:-1]) * (q_next[1:] - alpha * d.detach()[1:])
        h_q = critic.hidden(prev_action, obs)
        q1, q2 = critic.q(h_q, action)
        critic_loss = ((((q1[:-1] - y) ** 2) + ((q2[:-1] - y) ** 2)) * mask).sum() / mask.sum()
        critic_opt.zero_grad()
        critic_loss.backward()
        critic_opt.step()

        q_pi = torch.min(*critic.q(h_q.detach(), sample(mean, log_std)))
        actor_loss = ((alpha.detach() * d - q_pi)[:-1] * mask).sum() / mask.sum()
        actor_opt.zero_grad()
        actor_loss.backward()
        actor_opt.step()
        for p in critic.parameters():  # the actor's backward reached the critic's heads
            p.grad = None

        alpha_loss = (alpha * (DBAR - d.detach())[:-1] * mask).sum() / mask.sum()
        alpha_opt.zero_grad()
        alpha_loss.backward()
        alpha_opt.step()
        with torch.no_grad():
            for p, tp in zip(critic.parameters(), target.parameters()):
                tp.mul_(1 - TAU).add_(TAU * p)

    return update


def jax_update(rnn: str, seeds: int = 0):
    """A zero-argument function doing one jitted cosil-jax COSIL update on the same shapes
    (throughput.py's; with `seeds`, the update of that many vmapped seeds)."""
    import jax

    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    from throughput import make_update

    update = make_update(T - 1, 1, rnn=rnn, batch_size=B, seeds=seeds)
    return lambda: jax.block_until_ready(update())


def alternate(fns: dict, repeats: int) -> dict:
    for fn in fns.values():
        fn()  # compile / warm up
    times = {name: [] for name in fns}
    for _ in range(repeats):
        for name, fn in fns.items():
            start = time.perf_counter()
            fn()
            times[name].append(time.perf_counter() - start)
    return {name: (min(t) * 1e3, sorted(t)[len(t) // 2] * 1e3) for name, t in times.items()}


def sweep_child(args) -> int:
    """One timing of a sweep round, printed as the median in ms and nothing else: the
    torch update (--child peer) or ours of --seeds vmapped seeds (--child ours), on the
    one core --core, or on the first --pinned cores."""
    cores = sorted(os.sched_getaffinity(0))
    os.sched_setaffinity(0, {cores[args.core]} if args.core is not None else set(cores[:args.pinned]))
    fn = torch_update(args.rnn[0], 1) if args.child == "peer" else jax_update(args.rnn[0], args.seeds)
    _, median = alternate({args.child: fn}, args.repeats)[args.child]
    print(median)
    return 0


def median_ms(process: subprocess.Popen) -> float:
    """The number a timing child printed last (its median ms), once it has ended."""
    out, _ = process.communicate()
    if process.returncode:
        raise SystemExit(f"a timing child failed ({process.returncode})")
    return float(out.strip().splitlines()[-1])


def sweep(args) -> int:
    """A 4-seed sweep on 2 cores, the ways a user would run it: the peer as two 1-thread
    processes at once (2 seeds each, one after the other); ours as one program of 4
    vmapped seeds on both cores, and as two 1-thread processes of 2 vmapped seeds each.
    Rounds alternate so that a slow spell hits all alike."""
    def child(*extra):
        cmd = [sys.executable, __file__, "--repeats", str(args.repeats), "--rnn", args.rnn[0], *extra]
        return subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True)

    print(f"{time.strftime('%Y-%m-%d %H:%M:%S UTC', time.gmtime())}, a 4-seed sweep on 2 cores, {args.rnn[0]}, "
          f"B={B}, T={T}, median of {args.repeats} calls per round, ms per seed-update:", flush=True)
    layouts = {"peer (2 x 1-thread processes)": ("peer", 1), "ours (4 vmapped seeds)": ("ours", 4),
               "ours (2 x 1-thread processes of 2 seeds)": ("ours", 2)}
    times = {name: [] for name in layouts}
    for round_ in range(args.rounds):
        for name, (who, seeds) in layouts.items():
            if seeds == 4:  # one program on both cores
                times[name].append(median_ms(child("--child", who, "--pinned", "2", "--seeds", "4")) / 4)
            else:  # one process per core at once, each `seeds` seeds one update apart
                pair = [child("--child", who, "--core", str(core), "--seeds", str(seeds)) for core in (0, 1)]
                times[name].append(max(median_ms(p) for p in pair) / (2 * seeds))
        print(f"  round {round_ + 1}: " + ", ".join(f"{name} {t[-1]:.1f}" for name, t in times.items()), flush=True)
    medians = {name: sorted(t)[len(t) // 2] for name, t in times.items()}
    peer = medians.pop("peer (2 x 1-thread processes)")
    for name, ours in medians.items():
        print(f"  median of the rounds: peer {peer:.1f} ms, {name} {ours:.1f} ms per seed-update, "
              f"peer / ours {peer / ours:.2f}x", flush=True)
    return 0


def main():
    args = parse()
    if args.child:
        return sweep_child(args)
    if args.sweep:
        return sweep(args)
    if args.pinned is None:
        # Each thread count runs in its own process, pinned to that many cores before jax
        # and torch start their thread pools (XLA sizes its pool once, at start-up).
        for threads in args.threads:
            cmd = [sys.executable, __file__, "--repeats", str(args.repeats), "--rnn", *args.rnn,
                   "--pinned", str(threads)]
            code = subprocess.call(cmd)
            if code:
                return code
        return 0
    threads = args.pinned
    os.sched_setaffinity(0, set(sorted(os.sched_getaffinity(0))[:threads]))
    print(f"{time.strftime('%Y-%m-%d %H:%M:%S UTC', time.gmtime())}, {threads} core(s), "
          f"B={B}, T={T}, min / median of {args.repeats} alternated calls:", flush=True)
    for rnn in args.rnn:
        result = alternate({"peer (torch)": torch_update(rnn, threads), "cosil-jax": jax_update(rnn)}, args.repeats)
        (p_min, p_med), (o_min, o_med) = result["peer (torch)"], result["cosil-jax"]
        print(f"  {rnn}: peer {p_min:6.1f} / {p_med:6.1f} ms, ours {o_min:6.1f} / {o_med:6.1f} ms, "
              f"peer / ours {p_med / o_med:.2f}x at the median", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
