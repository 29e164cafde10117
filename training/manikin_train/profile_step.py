"""`python -m manikin_train profile-step --config configs/manikin-s.json [--batch B] [--window W] [--operators]`:
where a training step's time goes, one thread, on windows of the Bandai validation split: the
batch, the network's forward pass, the solver (`predict_pose`), the losses, the backward pass and
the optimizer, as shares of the step, and frames a second; `--operators` adds torch.profiler's
top operators; `--compile` runs network, solver and losses as one torch.compile'd function. docs/RESULTS.md has the figures."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import torch

from .model import StreamingModel
from .pose_assembly import predict_pose
from .train import TrainConfig, add_noise, drop_primed, forward_terms, gather_windows, losses, make_solver, network_inputs, primed, weighted_losses
from .training_data import WindowSampler, eval_set, limb_specs

PARTS = ("batch", "network", "solver", "losses", "backward", "optimizer")


def profile_step(config: Path, cache: Path, batch: int | None = None, window: int | None = None, steps: int = 15, operators: bool = False, compile: bool = False) -> dict:
    torch.set_num_threads(1)
    cfg = TrainConfig.load(Path(config), cache=str(cache))
    batch = batch or cfg.batch
    window = window or cfg.window
    fs = eval_set(Path(cfg.cache), "bandai", "validation", cfg.model.fps, cfg.model.reference_height)
    specs = limb_specs(fs.offsets)
    sampler = WindowSampler(fs, window, np.random.default_rng(0))
    gen = torch.Generator().manual_seed(0)
    model = StreamingModel(cfg.model)
    opt = torch.optim.AdamW(model.parameters(), lr=1e-4)
    spent = dict.fromkeys(PARTS, 0.0)

    # --compile: the training step's compiled function (network, solver and every loss term,
    # `train.forward_terms`; inductor, CPU); the parts are then timed together (under "network").
    compiled = torch.compile(forward_terms) if compile else None

    def step(record: bool = True) -> None:
        marks = [time.perf_counter()]
        c, first = sampler.sample(batch)
        b = add_noise(gather_windows(fs, c, first, window), gen, cfg.noise_position_m, cfg.noise_rotation_deg, five_point=cfg.model.five_point)
        marks.append(time.perf_counter())
        solver = make_solver(specs, c, fs.offsets, cfg.model.knee_softness)
        if compiled is not None:
            ls = weighted_losses(cfg.weights, compiled(model, b, solver, None))
            marks += [time.perf_counter()] * 3
        else:
            out, _ = model(*primed(*network_inputs(cfg.model, b), cfg.model.prime_steps), b["scale"], model.initial_state(batch))
            out = drop_primed(out, cfg.model.prime_steps)
            marks.append(time.perf_counter())
            wp, _ = predict_pose(cfg.model, out, solver, b["tracker_positions"], b["tracker_rotations"], b["feet"])
            marks.append(time.perf_counter())
            ls = losses(cfg, out, wp, b)
            marks.append(time.perf_counter())
        opt.zero_grad(set_to_none=True)
        ls["total"].backward()
        marks.append(time.perf_counter())
        torch.nn.utils.clip_grad_norm_(model.parameters(), 1.0)
        opt.step()
        marks.append(time.perf_counter())
        if record:
            for k, name in enumerate(PARTS):
                spent[name] += marks[k + 1] - marks[k]

    t_warm = time.perf_counter()
    for _ in range(3):
        step(record=False)
    warmup_s = time.perf_counter() - t_warm
    t0 = time.perf_counter()
    for _ in range(steps):
        step()
    dt = time.perf_counter() - t0
    result = {"batch": batch, "window": window, "compiled": compile, "warmup_s": round(warmup_s, 1), "ms_per_step": round(1000 * dt / steps, 1), "frames_per_s": round(steps * batch * window / dt),
              "share_pct": {k: round(100 * v / dt, 1) for k, v in spent.items()}}
    if operators:
        from torch.profiler import ProfilerActivity, profile

        with profile(activities=[ProfilerActivity.CPU]) as prof:
            for _ in range(3):
                step(record=False)
        result["top_operators"] = prof.key_averages().table(sort_by="self_cpu_time_total", row_limit=12)
    return result
