"""The PyTorch reference for `cargo bench --bench train_slot`: the updates of one training
slot at configs/paper.toml (4 UAVs, 10 WNs), written the way a careful PyTorch user would,
to put mahdrl's figures beside PyTorch's on the same machine. Not part of the test suite
and not needed to build or use mahdrl.

Per slot: 4 SAC updates (MODEL.md §9: actor obs 33 → 256³ → 6, V and target V state
132 → 256³ → 1, Q1 and Q2 135 → 256³ → 1; batch 128; all four losses at the pre-step
parameters, the actor loss through the Q nets with their parameters detached, one backward
pass, three Adam steps, the log α step and the soft update of the target V) and 4 DQN
updates (13 → 256³ → 10, batch 128, target net forward only, Adam). Environment step and
inference are left out, so the comparison favours PyTorch slightly.

    python3 benches/pytorch_slot.py [--threads N] [--slots N] [--fused-adam]

Prints the median, min and max ms per slot over the measured slots.
"""

import argparse
import statistics
import time

import torch
import torch.nn as nn
import torch.nn.functional as F
from torch.func import functional_call

B, OBS, STATE, ACT, H = 128, 33, 132, 3, [256, 256, 256]
DQN_OBS, DQN_ACT = 13, 10
LOG_STD_MIN, LOG_STD_MAX = -20.0, 2.0


ADAM = {}


def adam(params, lr):
    return torch.optim.Adam(params, lr=lr, **ADAM)


def mlp(inp, out):
    layers, d = [], inp
    for h in H:
        layers += [nn.Linear(d, h), nn.ReLU()]
        d = h
    layers.append(nn.Linear(d, out))
    return nn.Sequential(*layers)


class Sac:
    def __init__(self):
        self.actor = mlp(OBS, 2 * ACT)
        self.v = mlp(STATE, 1)
        self.v_target = mlp(STATE, 1)
        self.v_target.load_state_dict(self.v.state_dict())
        for p in self.v_target.parameters():
            p.requires_grad_(False)
        self.q1, self.q2 = mlp(STATE + ACT, 1), mlp(STATE + ACT, 1)
        self.log_alpha = torch.zeros(1, requires_grad=True)
        self.opt_actor = adam(self.actor.parameters(), 3e-4)
        self.opt_v = adam(self.v.parameters(), 3e-4)
        self.opt_q = adam(list(self.q1.parameters()) + list(self.q2.parameters()), 3e-4)
        self.opt_alpha = adam([self.log_alpha], 3e-4)

    def update(self, s, o, a, r, s2, done, gamma=0.99, tau=0.005, h_target=-3.0):
        alpha = self.log_alpha.exp().detach()
        out = self.actor(o)
        mean, log_std = out[:, :ACT], out[:, ACT:].clamp(LOG_STD_MIN, LOG_STD_MAX)
        std = log_std.exp()
        eps = torch.randn_like(mean)
        u = mean + std * eps
        a_pi = torch.tanh(u)
        logp = (
            (-0.5 * eps * eps - log_std - 0.9189385332046727)
            - 2.0 * (0.6931471805599453 - u - F.softplus(-2.0 * u))
        ).sum(1, keepdim=True)
        sa_pi = torch.cat([s, a_pi], 1)
        frozen1 = {k: p.detach() for k, p in self.q1.named_parameters()}
        frozen2 = {k: p.detach() for k, p in self.q2.named_parameters()}
        qmin = torch.min(
            functional_call(self.q1, frozen1, (sa_pi,)),
            functional_call(self.q2, frozen2, (sa_pi,)),
        )
        with torch.no_grad():
            y = r + gamma * (1.0 - done) * self.v_target(s2)
        sa = torch.cat([s, a], 1)
        loss_q = 0.5 * F.mse_loss(self.q1(sa), y) + 0.5 * F.mse_loss(self.q2(sa), y)
        loss_v = 0.5 * F.mse_loss(self.v(s), (qmin - alpha * logp).detach())
        loss_actor = (alpha * logp - qmin).mean()
        loss_alpha = -(self.log_alpha * (logp.detach() + h_target)).mean()
        for opt in (self.opt_q, self.opt_v, self.opt_actor, self.opt_alpha):
            opt.zero_grad(set_to_none=True)
        (loss_q + loss_v + loss_actor + loss_alpha).backward()
        for opt in (self.opt_q, self.opt_v, self.opt_actor, self.opt_alpha):
            opt.step()
        with torch.no_grad():
            for t, p in zip(self.v_target.parameters(), self.v.parameters()):
                t.mul_(1.0 - tau).add_(p, alpha=tau)


class Dqn:
    def __init__(self):
        self.q = mlp(DQN_OBS, DQN_ACT)
        self.target = mlp(DQN_OBS, DQN_ACT)
        self.target.load_state_dict(self.q.state_dict())
        for p in self.target.parameters():
            p.requires_grad_(False)
        self.opt = adam(self.q.parameters(), 1e-3)

    def update(self, o, a, r, o2, done, gamma=0.99):
        with torch.no_grad():
            y = r + gamma * (1.0 - done) * self.target(o2).max(1, keepdim=True).values
        q = self.q(o).gather(1, a)
        loss = 0.5 * F.mse_loss(q, y)
        self.opt.zero_grad(set_to_none=True)
        loss.backward()
        self.opt.step()


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--slots", type=int, default=40)
    ap.add_argument("--uavs", type=int, default=4)
    ap.add_argument("--fused-adam", action="store_true", help="torch.optim.Adam(fused=True)")
    args = ap.parse_args()
    if args.fused_adam:
        ADAM["fused"] = True
    torch.set_num_threads(args.threads)
    torch.manual_seed(1)
    sacs = [Sac() for _ in range(args.uavs)]
    dqns = [Dqn() for _ in range(args.uavs)]
    # eight different random batches per learner, cycled (as the Rust benchmarks do)
    sac_batches = [
        (
            torch.rand(B, STATE) * 2 - 1,
            torch.rand(B, OBS) * 2 - 1,
            torch.rand(B, ACT) * 2 - 1,
            torch.rand(B, 1),
            torch.rand(B, STATE) * 2 - 1,
            torch.zeros(B, 1),
        )
        for _ in range(8)
    ]
    dqn_batches = [
        (
            torch.rand(B, DQN_OBS),
            torch.randint(0, DQN_ACT, (B, 1)),
            torch.rand(B, 1),
            torch.rand(B, DQN_OBS),
            torch.zeros(B, 1),
        )
        for _ in range(8)
    ]

    def slot(i):
        for sac, dqn in zip(sacs, dqns):
            sac.update(*sac_batches[i % 8])
            dqn.update(*dqn_batches[i % 8])

    for i in range(10):
        slot(i)
    times = []
    for i in range(args.slots):
        t = time.perf_counter()
        slot(i)
        times.append((time.perf_counter() - t) * 1e3)
    print(
        f"torch {torch.__version__}, {args.threads} threads, {args.uavs} UAVs, "
        f"Adam {'fused' if args.fused_adam else 'default'}: "
        f"ms per slot median {statistics.median(times):.1f} "
        f"(min {min(times):.1f}, max {max(times):.1f}) over {args.slots} slots"
    )


if __name__ == "__main__":
    main()
