#!/usr/bin/env python3
"""One TD3 update in PyTorch (CPU), the same computation as `slamnav-sim bench-td3`: twin
critics obs→h1, (+2 action) →h2→1, optionally LayerNorm (no gain or bias) on their hidden
layers; actor obs→hidden→2 tanh; Adam; target smoothing; actor and Polyak target update every
second call. Defaults are the paper's sizes (actor 3×512, critics 512-512). Prints JSON."""
import argparse
import copy
import json
import statistics
import time

import torch
from torch import nn


def mlp(sizes, out_act=None):
    layers = []
    for i in range(len(sizes) - 1):
        layers.append(nn.Linear(sizes[i], sizes[i + 1]))
        if i < len(sizes) - 2:
            layers.append(nn.ReLU())
    if out_act:
        layers.append(out_act)
    return nn.Sequential(*layers)


class Critic(nn.Module):
    def __init__(self, obs, act, h1=512, h2=512, layer_norm=False):
        super().__init__()
        self.l1 = nn.Linear(obs, h1)
        self.l2 = nn.Linear(h1 + act, h2)
        self.l3 = nn.Linear(h2, 1)
        self.norm = (lambda x: nn.functional.layer_norm(x, x.shape[-1:])) if layer_norm else (lambda x: x)

    def forward(self, o, a):
        x = torch.relu(self.norm(self.l1(o)))
        x = torch.relu(self.norm(self.l2(torch.cat([x, a], 1))))
        return self.l3(x)


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--batch", type=int, default=256)
    p.add_argument("--updates", type=int, default=40)
    p.add_argument("--obs-dims", type=int, default=136)
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--actor-hidden", default="512,512,512")
    p.add_argument("--critic-hidden", default="512,512")
    p.add_argument("--layer-norm", action="store_true")
    a = p.parse_args()
    torch.set_num_threads(a.threads)
    torch.manual_seed(0)
    obs, act, b = a.obs_dims, 2, a.batch
    actor_hidden = [int(w) for w in a.actor_hidden.split(",")]
    h1, h2 = (int(w) for w in a.critic_hidden.split(","))
    actor = mlp([obs, *actor_hidden, act], nn.Tanh())
    q1, q2 = Critic(obs, act, h1, h2, a.layer_norm), Critic(obs, act, h1, h2, a.layer_norm)
    actor_t, q1_t, q2_t = copy.deepcopy(actor), copy.deepcopy(q1), copy.deepcopy(q2)
    opt_a = torch.optim.Adam(actor.parameters(), lr=1e-4)
    opt_c = torch.optim.Adam(list(q1.parameters()) + list(q2.parameters()), lr=1e-3)
    data = [torch.rand(b * 4, obs) * 2 - 1, torch.rand(b * 4, act) * 2 - 1, torch.randn(b * 4, 1), (torch.rand(b * 4, 1) < 0.01).float()]
    times = []
    for k in range(a.updates + 5):
        idx = torch.randint(0, b * 4, (b,))
        o, ac, r, d = (t[idx] for t in data)
        o2 = o
        t0 = time.perf_counter()
        with torch.no_grad():
            noise = (torch.randn(b, act) * 0.2).clamp(-0.5, 0.5)
            a2 = (actor_t(o2) + noise).clamp(-1, 1)
            y = r + 0.99 * (1 - d) * torch.min(q1_t(o2, a2), q2_t(o2, a2))
        loss = ((q1(o, ac) - y) ** 2).mean() + ((q2(o, ac) - y) ** 2).mean()
        opt_c.zero_grad()
        loss.backward()
        opt_c.step()
        if k % 2 == 1:
            la = -q1(o, actor(o)).mean()
            opt_a.zero_grad()
            la.backward()
            opt_a.step()
            with torch.no_grad():
                for net, tgt in ((actor, actor_t), (q1, q1_t), (q2, q2_t)):
                    for p_, pt in zip(net.parameters(), tgt.parameters()):
                        pt.mul_(0.995).add_(p_, alpha=0.005)
        if k >= 5:
            times.append((time.perf_counter() - t0) * 1e3)
    print(json.dumps({"framework": f"pytorch {torch.__version__}", "threads": a.threads, "batch_size": b,
                      "actor_hidden": actor_hidden, "critic_hidden": [h1, h2], "layer_norm": a.layer_norm,
                      "mean_ms": statistics.mean(times), "median_ms": statistics.median(times), "updates": a.updates}))


if __name__ == "__main__":
    main()
