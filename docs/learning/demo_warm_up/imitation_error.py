#!/usr/bin/env python3
"""How well a checkpoint's actor imitates the demonstrations in its own replay.

Reads `uavN_tier1.safetensors` (the actor, a ReLU MLP whose head is [mean | log_std]) and
`uavN_tier1_replay.safetensors` (obs, action, demo) of one checkpoint folder, computes the
deterministic action tanh(mean(o)) on every demonstration row and compares it with the stored
(demonstrated) action. Prints one CSV row per UAV:

    run,seed,uav,demo_rows,rows,rms_a0,rms_a1,rms_a2,wet_agreement,median_heading_err_deg,p90_heading_err_deg,speed_map

The heading error is measured as an angle (the wrap at east respected): under the affine and
rectified maps φ = π(a0 + 1); under the Cartesian map φ = atan2(a1, a0) (rows that hover,
V < 1 m/s, are left out of the heading error there). numpy only.

Usage: imitation_error.py RUN SEED CHECKPOINT_DIR SPEED_MAP [--header]
"""
import json
import struct
import sys

import numpy as np


def load(path):
    b = open(path, "rb").read()
    n = struct.unpack("<Q", b[:8])[0]
    header = json.loads(b[8 : 8 + n])
    base, out = 8 + n, {}
    for k, v in header.items():
        if k == "__metadata__":
            continue
        s, e = v["data_offsets"]
        dt = {"F32": np.float32, "U32": np.uint32}[v["dtype"]]
        out[k] = np.frombuffer(b[base + s : base + e], dtype=dt).reshape(v["shape"])
    return out


def actor_mean(actor, obs):
    layers = sorted({k.split(".")[1] for k in actor if k.startswith("actor.")}, key=lambda l: int(l[1:]))
    x = obs
    for i, l in enumerate(layers):
        x = x @ actor[f"actor.{l}.weight"] + actor[f"actor.{l}.bias"]
        if i < len(layers) - 1:
            x = np.maximum(x, 0.0)
    return np.tanh(x[:, :3])


def headings(a, speed_map):
    if speed_map == "cartesian":
        return np.arctan2(a[:, 1], a[:, 0]), np.hypot(a[:, 0], a[:, 1])
    return np.pi * (a[:, 0] + 1.0), np.ones(len(a))


def main():
    run, seed, ck, speed_map = sys.argv[1:5]
    if "--header" in sys.argv:
        print("run,seed,uav,demo_rows,rows,rms_a0,rms_a1,rms_a2,wet_agreement,"
              "median_heading_err_deg,p90_heading_err_deg,speed_map")
    uav = 1
    while True:
        try:
            actor = load(f"{ck}/uav{uav}_tier1.safetensors")
            replay = load(f"{ck}/uav{uav}_tier1_replay.safetensors")
        except FileNotFoundError:
            break
        demo = replay["demo"] > 0.5
        act = replay["action"][demo]
        pred = actor_mean(actor, replay["obs"][demo])
        rms = np.sqrt(((pred - act) ** 2).mean(axis=0))
        wet = ((pred[:, 2] > 0) == (act[:, 2] > 0)).mean()
        (phi_p, _), (phi_a, moving) = headings(pred, speed_map), headings(act, speed_map)
        keep = moving * 30.0 >= 1.0 if speed_map == "cartesian" else np.ones(len(act), bool)
        err = np.degrees(np.abs(np.angle(np.exp(1j * (phi_p - phi_a)))))[keep]
        print(f"{run},{seed},{uav},{demo.sum()},{len(demo)},{rms[0]:.4f},{rms[1]:.4f},{rms[2]:.4f},"
              f"{wet:.4f},{np.median(err):.2f},{np.percentile(err, 90):.2f},{speed_map}")
        uav += 1


if __name__ == "__main__":
    main()
