"""A plain PyTorch implementation of relnav's SCG predictor, to time beside relnav's own training.

Issue 11 point 7 asks that relnav train its predictor at least 2x as fast as "a plain
PyTorch implementation of this same model (same layers and parameter counts, dense
all-pairs tensors as the paper's lineage writes them, the same 20 batches of ETH-UCY
eth)". This file is that implementation for the SCG preset (static complete graph), as
`ModelSection::preset(Preset::Scg).resolve(DatasetName::EthUcy, 8, 12)` configures it in
worker/src/predict/{config,model,encoder,decoder,nn,loss,train}.rs:

- Encoder (Section IV-B), on the last T_h = 8 frames: f_h, a 3-layer MLP 32-128-128-128
  on positions and velocities; GAT attention alpha_ij = masked softmax_j of
  LeakyReLU_0.2(a^T [W v_i, W v_j]); f^1_CG,e, a 3-layer MLP 256-128-128-128 on
  [alpha_ij / (alpha_ij + alpha_ji) v_i, alpha_ji / (alpha_ij + alpha_ji) v_j];
  v^social = f^1_CG,v(sum_j alpha_ij e^1_ij); v^1 = [v^self, v^social]; f^2_CG,e, a
  3-layer MLP 512-128-128-3 on [v^1_i, v^1_j], giving the edge-type logits; f_PIM, a
  3-layer MLP 256-128-128-5 on v^1 (computed, as relnav computes it, though SCG does not
  read it).
- Edges: one soft Gumbel-softmax sample (tau 0.5, g = -log(eps - log(U + eps)), eps
  1e-10) of the logits of the observed window, kept for the whole future (static).
- Decoder (Section IV-C), through the sliding window: 3 relational steps of T_p = 4
  frames; each re-encodes the last 8 frames (ground truth, then its own predicted means)
  and decodes dx for 4 frames: per edge type l = 1, 2 a 3-layer MLP 512-128-128-128 on
  [v^1_i, v^1_j], messages sum_j z_ij,l f_l(..) over real neighbours, averaged over the 2
  types ("no edge", type 0, sends nothing); f~_v, a 3-layer MLP 384-128-128-128 on
  [v^self, edge messages, zero hyperedge messages]; f~_output, 128-128-8; mu_{t+1} =
  x_t + dx_t.
- Loss (Section IV-F): L_Rec = sum of (x - mu)^2 / (2 sigma^2) with sigma^2 = 1/2 (the
  paper's sum of squared errors) plus KL(q || uniform) with weight 1, both summed over
  real agents / real edges and divided by the batch's real agents; relnav also builds
  the sharpness and sparsity terms at weight 0, and so does this.
- Step: forward, loss, backward, burn's per-parameter gradient-norm clip (each tensor's
  gradient scaled to norm <= 1), Adam (lr 1e-3, betas 0.9 / 0.999, eps 1e-5 as burn).

Every tensor is dense, `[batch, n, n, ..]` over all agent pairs with padded agents and
self-pairs masked, as NRI / EvolveGraph write it: no real-pairs-only tricks, no split
first layers, no sub-batches. The parameters of the modules SCG does not use (the
hypergraph encoder and decoder functions, GRU-CG, GRU-HG) exist as in relnav, so the
parameter count is relnav's; it is checked against the dump and the script stops if it
differs. Eager PyTorch only: no torch.compile, no TorchScript.

Usage: `relnav bench predict --preset scg --data DATA --dump-batches B.json`, then
`python torch_scg.py B.json [--threads N]`. The dump's warm-up batches train untimed,
then each timed batch is one timed step; the last line printed is one JSON object.
"""

import argparse
import json
import math
import sys
import time

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

# relnav's constants (encoder.rs, nn.rs, loss.rs).
LEAKY_SLOPE = 0.2
EPS = 1e-10
GUMBEL_EPS = 1e-10
LOG_EPS = 1e-10
FORMAT = "relnav-bench-batches v1"


class Mlp(nn.Module):
    """Linear layers with ReLU between them and a linear last layer (nn.rs `Mlp`)."""

    def __init__(self, d_input, hidden, d_output, n_layers):
        super().__init__()
        widths = [d_input] + [hidden] * (n_layers - 1) + [d_output]
        self.layers = nn.ModuleList(nn.Linear(a, b) for a, b in zip(widths[:-1], widths[1:]))

    def forward(self, x):
        for layer in self.layers[:-1]:
            x = F.relu(layer(x))
        return self.layers[-1](x)


def all_pairs(a, b):
    """[a_i, b_j] for every pair: [B, N, da], [B, N, db] -> [B, N, N, da + db], index [b, i, j]."""
    batch, n, _ = a.shape
    receivers = a.unsqueeze(2).expand(batch, n, n, a.shape[2])
    senders = b.unsqueeze(1).expand(batch, n, n, b.shape[2])
    return torch.cat([receivers, senders], dim=3)


def weighted_softmax(scores, weights):
    """w_k exp(x_k) / sum_l w_l exp(x_l) over the last axis (nn.rs `weighted_softmax`)."""
    top = scores.detach().amax(dim=-1, keepdim=True)
    e = torch.exp(scores - top) * weights
    return e / (e.sum(dim=-1, keepdim=True) + 1e-10)


def gumbel_softmax(logits, tau, generator):
    """Soft Gumbel-softmax sample over the last axis (training: relnav's hard = false)."""
    u = torch.rand(logits.shape, generator=generator)
    g = -torch.log(GUMBEL_EPS - torch.log(u + GUMBEL_EPS))
    return F.softmax((logits + g) / tau, dim=-1)


class Encoder(nn.Module):
    """encoder.rs `Encoder`; the hypergraph modules are held for the parameter count only."""

    def __init__(self, c):
        super().__init__()
        h = c["hidden"]
        self.history = Mlp(c["encoding_horizon"] * 4, h, h, 3)
        self.attention_w = nn.Linear(h, h, bias=False)
        self.attention_a = nn.Linear(h, 2, bias=False)
        self.edge1 = Mlp(2 * h, h, h, 3)
        self.node1 = Mlp(h, h, h, 3)
        self.edge2 = Mlp(4 * h, h, c["edge_types"], 3)
        self.incidence = Mlp(2 * h, h, c["max_hyperedges"], 3)
        # Unused by SCG (group branch off), as in relnav's Predictor.
        self.hyper_edge1 = Mlp(2 * h, h, h, 3)
        self.hyper_w1 = nn.Linear(h, h, bias=False)
        self.hyper_w2 = nn.Linear(2 * h, h, bias=False)
        self.hyper_a = nn.Linear(h, 2, bias=False)
        self.hyper_node1 = Mlp(h, h, h, 3)
        self.hyper_edge2 = Mlp(h, h, c["hyperedge_types"], 3)

    def pairwise(self, window, node_mask, edge_mask, edge_logits=True, membership=True):
        """f_h, eq. graph_attention and both edge rounds on window [B, N, T_h, 2].

        Returns (v_self [B, N, h], v1 [B, N, 2h], edge logits [B, N, N, L_CG] or None).
        """
        batch, n, horizon, _ = window.shape
        velocity = window[:, :, 1:] - window[:, :, :-1]
        velocity = torch.cat([window.new_zeros(batch, n, 1, 2), velocity], dim=2)  # [B, N, T, 2]
        features = torch.cat([window, velocity], dim=3).reshape(batch, n, horizon * 4)  # [B, N, 4T]
        node = node_mask.unsqueeze(2)  # [B, N, 1]
        v_self = self.history(features) * node  # [B, N, h]

        # alpha_ij = softmax_j LeakyReLU(a^T [W v_i, W v_j]) over real neighbours j != i.
        scores = self.attention_a(self.attention_w(v_self))  # [B, N, 2]
        raw = F.leaky_relu(scores[:, :, 0:1] + scores[:, :, 1].unsqueeze(1), LEAKY_SLOPE)  # [B, N, N]
        alpha = weighted_softmax(raw, edge_mask)  # [B, N, N]
        # e^1_ij = f^1([alpha_ij / (alpha_ij + alpha_ji) v_i, alpha_ji / (alpha_ij + alpha_ji) v_j]).
        share = alpha / (alpha + alpha.transpose(1, 2) + EPS)  # [B, N, N]
        left = v_self.unsqueeze(2) * share.unsqueeze(3)  # [B, N, N, h]: share_ij v_i
        right = v_self.unsqueeze(1) * share.transpose(1, 2).unsqueeze(3)  # [B, N, N, h]: share_ji v_j
        e1 = self.edge1(torch.cat([left, right], dim=3))  # [B, N, N, h]
        # v^social_i = f^1_v(sum_j alpha_ij e^1_ij); alpha is 0 off the real pairs.
        aggregated = torch.matmul(alpha.unsqueeze(2), e1).squeeze(2)  # [B, N, h]
        v_social = self.node1(aggregated)  # [B, N, h]
        v1 = torch.cat([v_self, v_social], dim=2) * node  # [B, N, 2h]
        logits = None
        if edge_logits:
            logits = self.edge2(all_pairs(v1, v1)) * edge_mask.unsqueeze(3)  # [B, N, N, L_CG]
        if membership:
            self.incidence(v1)  # f_PIM: relnav computes it on every encoding; SCG reads none of it.
        return v_self, v1, logits


class Decoder(nn.Module):
    """decoder.rs `Decoder` with the hypergraph branch off (its messages are zeros)."""

    def __init__(self, c, period):
        super().__init__()
        h = c["hidden"]
        self.edge_fns = nn.ModuleList(Mlp(4 * h, h, h, 3) for _ in range(1, c["edge_types"]))
        self.hyperedge_fns = nn.ModuleList(Mlp(2 * h, h, h, 3) for _ in range(1, c["hyperedge_types"]))
        self.node = Mlp(3 * h, h, h, 3)
        self.output = Mlp(h, h, period * 2, 2)
        self.period = period

    def forward(self, v_self, v1, z, edge_mask):
        """dx for the next period, [B, N, period, 2], from z [B, N, N, L_CG]."""
        batch, n, h = v_self.shape
        pairs = all_pairs(v1, v1)  # [B, N, N, 4h]
        weights = z[..., 1:] * edge_mask.unsqueeze(3)  # [B, N, N, L_CG - 1]
        messages = v_self.new_zeros(batch, n, h)
        for l, f in enumerate(self.edge_fns):
            # sum_j z_ij,l f_l([v^1_i, v^1_j])
            messages = messages + torch.matmul(weights[..., l].unsqueeze(2), f(pairs)).squeeze(2)  # [B, N, h]
        messages = messages / len(self.edge_fns)
        hyperedge_messages = v_self.new_zeros(batch, n, h)
        v = self.node(torch.cat([v_self, messages, hyperedge_messages], dim=2))  # [B, N, h]
        return self.output(v).reshape(batch, n, self.period, 2)


class StackedGru(nn.Module):
    """GRU-CG / GRU-HG (nn.rs `StackedGru`): 2 GRU layers and a linear head. Unused by SCG."""

    def __init__(self, d_input, hidden, d_output, n_layers):
        super().__init__()
        self.layers = nn.GRU(d_input, hidden, num_layers=n_layers, batch_first=True)
        self.head = nn.Linear(hidden, d_output)


class Predictor(nn.Module):
    """model.rs `Predictor` for an all-static pairwise variant decoded through the sliding window."""

    def __init__(self, c):
        super().__init__()
        if (c["pairwise"], c["group"]) != ("static", "none"):
            sys.exit(f"torch_scg.py implements SCG only, not pairwise={c['pairwise']} group={c['group']}")
        if c["static_decoding"] != "sliding_window":
            sys.exit(f"torch_scg.py decodes through the sliding window, not {c['static_decoding']}")
        self.c = c
        self.period = min(c["prediction_period"], c["pred_len"])
        self.encoder = Encoder(c)
        self.decoder = Decoder(c, self.period)
        self.gru_cg = StackedGru(c["edge_types"], c["gru_hidden"], c["edge_types"], 2)
        self.gru_hg = StackedGru(c["hyperedge_types"], c["gru_hidden"], c["hyperedge_types"], 2)

    def rollout(self, observed, mask, generator, lean=False):
        """Means [B, N, pred_len, 2], q(z) [B, N, N, L_CG] and the edge mask of one soft sample."""
        c = self.c
        horizon, pred_len, period = c["encoding_horizon"], c["pred_len"], self.period
        n = observed.shape[1]
        eye = torch.eye(n, dtype=observed.dtype)
        edge_mask = mask.unsqueeze(2) * mask.unsqueeze(1) * (1.0 - eye)  # [B, N, N]
        track = observed[:, :, -horizon:]  # [B, N, T_h, 2]
        v_self, v1, logits = self.encoder.pairwise(track, mask, edge_mask, membership=not lean)
        q = F.softmax(logits, dim=3)  # [B, N, N, L_CG]
        z = gumbel_softmax(logits, c["tau"], generator)  # [B, N, N, L_CG], kept for every step
        means = []
        for beta in range(math.ceil(pred_len / period)):
            if beta > 0:
                # The window slides over the model's own means; relnav also recomputes the
                # (static, so unread) edge logits here.
                v_self, v1, _ = self.encoder.pairwise(
                    track[:, :, -horizon:], mask, edge_mask, edge_logits=not lean, membership=not lean
                )
            dx = self.decoder(v_self, v1, z, edge_mask)  # [B, N, period, 2]
            steps = min(period, pred_len - beta * period)
            future = dx[:, :, :steps].cumsum(dim=2) + track[:, :, -1:]  # [B, N, steps, 2]
            means.append(future)
            track = torch.cat([track, future], dim=2)
        return torch.cat(means, dim=2), q, edge_mask


def loss(model, means, future, mask, q, edge_mask, lean=False):
    """loss.rs `loss` for one static pairwise step: L_Rec + kl_weight KL (+ SH, SP at relnav's weights)."""
    c = model.c
    n_agents = mask.sum().clamp_min(1.0)
    squared = (means - future).pow(2) * mask[:, :, None, None]
    reconstruction = squared.sum() / (2.0 * c["output_variance"]) / n_agents
    weight = edge_mask.unsqueeze(3)  # [B, N, N, 1]
    log_q = q.clamp_min(LOG_EPS).log()
    kl = (q * (log_q + math.log(q.shape[3])) * weight).sum() / n_agents
    total = reconstruction + c["kl_weight"] * kl
    if not lean or c["sharpness_weight"] != 0.0:
        total = total + c["sharpness_weight"] * ((-q * log_q) * weight).sum() / n_agents
    if not lean or c["sparsity_weight"] != 0.0:
        total = total + c["sparsity_weight"] * (-log_q[..., 0:1] * weight).sum() / n_agents
    # L_SM needs two relational steps of q (a static branch has one): relnav's is 0.
    return total, reconstruction, kl


def clip_per_parameter(parameters, threshold):
    """burn's GradientClippingConfig::Norm: each gradient scaled by min(1, t / (||g|| + tiny))."""
    tiny = torch.finfo(torch.float32).tiny
    for p in parameters:
        if p.grad is not None:
            norm = torch.linalg.vector_norm(p.grad)
            p.grad.mul_(torch.clamp(threshold / (norm + tiny), max=1.0))


def group_of(name):
    """The module a parameter belongs to, comparable across relnav and this port
    (`encoder.edge1`, `decoder.edge_fns.0`, `gru_cg.layers`)."""
    parts = name.split(".")
    if parts[0] == "decoder" and parts[1].endswith("_fns"):
        return ".".join(parts[:3])
    return ".".join(parts[:2])


def check_parameters(model, dump):
    """Stops unless the parameter count, in total and per module, is relnav's."""
    ours = {}
    for name, p in model.named_parameters():
        ours[group_of(name)] = ours.get(group_of(name), 0) + p.numel()
    theirs = {}
    for tensor in dump["parameter_tensors"]:
        key = group_of(tensor["name"])
        theirs[key] = theirs.get(key, 0) + math.prod(tensor["shape"])
    total = sum(p.numel() for p in model.parameters())
    print(f"parameters: {total:,} here, {dump['parameters']:,} in relnav")
    if total != dump["parameters"] or ours != theirs:
        for key in sorted(set(ours) | set(theirs)):
            if ours.get(key) != theirs.get(key):
                print(f"  {key}: {ours.get(key, 0):,} here, {theirs.get(key, 0):,} in relnav", file=sys.stderr)
        sys.exit("parameter counts differ from relnav's: the port is not the same model")
    return total


def load_batches(dump):
    """Each dumped batch as numpy arrays: positions [B, N, F, 2], mask [B, N]."""
    b, frames = dump["batch_size"], dump["n_frames"]
    out = []
    for batch in dump["batches"]:
        n = batch["max_agents"]
        positions = np.asarray(batch["positions"], dtype=np.float32).reshape(b, n, frames, 2)
        mask = np.asarray(batch["mask"], dtype=np.float32).reshape(b, n)
        out.append((batch, positions, mask))
    return out


def self_test(model, dump, generator_seed):
    """Garbage written into padded rows changes no real agent's prediction (masking)."""
    for batch, positions, mask in load_batches(dump):
        if (mask == 0).any():
            break
    else:
        print("self-test: no batch has padding; skipped")
        return
    obs = dump["obs_len"]
    dirty = positions.copy()
    dirty[mask == 0] = 1000.0
    outputs = []
    with torch.no_grad():
        for p in (positions, dirty):
            generator = torch.Generator().manual_seed(generator_seed)
            means, _, _ = model.rollout(torch.from_numpy(p[:, :, :obs]), torch.from_numpy(mask), generator)
            outputs.append(means[torch.from_numpy(mask) == 1])
    diff = (outputs[0] - outputs[1]).abs().max().item()
    print(f"self-test: step {batch['step']}, padded rows set to 1000: real predictions differ by {diff:.2e}")
    if not diff < 1e-4:
        sys.exit("self-test failed: padded agents change real predictions")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("dump", help="the JSON of `relnav bench predict --preset scg --dump-batches`")
    parser.add_argument("--threads", type=int, help="torch.set_num_threads (default: torch's own)")
    parser.add_argument("--max-steps", type=int, help="time only the first N timed batches (default: all)")
    parser.add_argument("--seed", type=int, default=0, help="initial weights and Gumbel noise")
    parser.add_argument(
        "--lean",
        action="store_true",
        help="skip what relnav computes but SCG never reads (f_PIM, the re-encoded edge logits, 0-weighted terms)",
    )
    parser.add_argument("--self-test", action="store_true", help="check that padded agents change nothing, first")
    args = parser.parse_args()

    if args.threads is not None:
        torch.set_num_threads(args.threads)
    with open(args.dump) as file:
        dump = json.load(file)
    if dump.get("format") != FORMAT:
        sys.exit(f"{args.dump}: format {dump.get('format')!r}, expected {FORMAT!r}")
    c = dump["model"]
    torch.manual_seed(args.seed)
    model = Predictor(c)
    parameters = check_parameters(model, dump)
    if args.self_test:
        self_test(model, dump, args.seed + 2)
    optimizer = torch.optim.Adam(model.parameters(), lr=dump["lr"], betas=(0.9, 0.999), eps=1e-5)
    generator = torch.Generator().manual_seed(args.seed + 1)
    obs = dump["obs_len"]

    batches = load_batches(dump)
    warmup = [entry for entry in batches if entry[0]["warmup"]]
    timed = [entry for entry in batches if not entry[0]["warmup"]][: args.max_steps]
    print(
        f"torch {torch.__version__}, {torch.get_num_threads()} threads, {dump['dataset']}, preset {dump['preset']}, "
        f"{len(warmup)} warm-up + {len(timed)} timed steps, batch {dump['batch_size']}, lean {args.lean}"
    )
    times, windows, agents, rows = [], 0, 0, 0
    for batch, positions, mask in warmup + timed:
        started = time.perf_counter()
        all_frames = torch.from_numpy(positions)
        mask_t = torch.from_numpy(mask)
        observed, future = all_frames[:, :, :obs], all_frames[:, :, obs:]
        means, q, edge_mask = model.rollout(observed, mask_t, generator, lean=args.lean)
        total, reconstruction, kl = loss(model, means, future, mask_t, q, edge_mask, lean=args.lean)
        optimizer.zero_grad(set_to_none=True)
        total.backward()
        clip_per_parameter(model.parameters(), dump["grad_clip"])
        optimizer.step()
        value = total.item()
        ms = (time.perf_counter() - started) * 1e3
        if not math.isfinite(value):
            sys.exit(f"step {batch['step']}: loss {value}")
        if batch["warmup"]:
            continue
        n = batch["max_agents"]
        real = sum(k * k for k in batch["n_agents"])
        print(
            f"  step {len(times):2}: {n:3} agent rows, {real:6} real / {len(batch['n_agents']) * n * n:6} padded pairs, "
            f"{ms:7.0f} ms, loss {value:.3f} (rec {reconstruction.item():.3f}, kl {kl.item():.3f})"
        )
        times.append(ms)
        windows += len(batch["n_agents"])
        agents += sum(batch["n_agents"])
        rows += n
    if not times:
        sys.exit("no timed steps")
    ordered = sorted(times)

    def at(q):  # relnav's percentile: the sorted value at round((len - 1) q)
        return ordered[round((len(ordered) - 1) * q)]

    figures = {
        "samples_per_s": windows / (sum(times) / 1e3),
        "samples_per_s_at_median": dump["batch_size"] / (at(0.5) / 1e3),
        "p50_ms": at(0.5),
        "p10_ms": at(0.1),
        "p90_ms": at(0.9),
        "threads": torch.get_num_threads(),
        "steps": len(times),
        "batch_size": dump["batch_size"],
        "mean_agents": agents / windows,
        "mean_max_agents": rows / len(times),
        "parameters": parameters,
        "preset": dump["preset"],
        "lean": args.lean,
        "torch": torch.__version__,
    }
    print(
        f"torch_scg: {figures['samples_per_s']:.1f} samples/s overall, {figures['p50_ms']:.0f} ms/step median "
        f"(p10 {figures['p10_ms']:.0f}, p90 {figures['p90_ms']:.0f}), {figures['threads']} threads"
    )
    print(json.dumps(figures))


if __name__ == "__main__":
    main()
