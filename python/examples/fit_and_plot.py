#!/usr/bin/env python3
"""Fit a dataset on a btf-server, download the model, evaluate it and plot it.

    python fit_and_plot.py DATASET [--server URL] [--token-file FILE] [--out plot.png]

DATASET is a Bonn folder or .zip (btf-synth -o DATASET makes one). The server and token are found as
btf-client finds them when not given. Plots the model's finest level as the dataset's camera sees it
for one light and view (what `btf-client render --texel-space` shows) and one texel's value as the
light moves across the hemisphere's plane of incidence."""
import argparse

import numpy as np

from btf_srbf import Client, read_model


def direction(theta_deg: float, phi_deg: float) -> np.ndarray:
    t, p = np.radians(theta_deg), np.radians(phi_deg)
    return np.array([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("dataset")
    parser.add_argument("--server")
    parser.add_argument("--token-file")
    parser.add_argument("--out", default="model.png")
    args = parser.parse_args()

    client = Client(server=args.server, token_file=args.token_file)
    job = client.submit(args.dataset, lobes=8, iterations=20)
    print(f"job {job} submitted to {client.settings.url}")
    client.watch(job, on_progress=lambda j: print(f"  {j['state']} {100 * (j.get('progress') or {}).get('done', 0):.0f}%", end="\r"))
    model = read_model(client.download(job, "model.btfm"))
    print(f"\nmodel.btfm: J={model.lobes} K={model.modes} {model.reparam}, levels {[lv.width for lv in model.levels]}")

    level = model.levels[0]
    ys, xs = np.mgrid[0:level.height, 0:level.width]
    image = model.evaluate(0, xs.ravel(), ys.ravel(), direction(40, 315), direction(45, 270), clamp=True)
    thetas = np.linspace(-80, 80, 161)
    lights = np.array([direction(abs(t), 0 if t >= 0 else 180) for t in thetas])
    curve = model.evaluate(0, level.width // 2, level.height // 2, lights, direction(0, 0), clamp=True)

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, (left, right) = plt.subplots(1, 2, figsize=(10, 4.5))
    left.imshow(np.clip(image.reshape(level.height, level.width, 3), 0, 1), interpolation="nearest")
    left.set_title("light (40, 315), view (45, 270)")
    for c, colour in enumerate("rgb"):
        right.plot(thetas, curve[:, c], colour)
    right.set_xlabel("light theta in the x-z plane (degrees), view straight down")
    right.set_title("the centre texel")
    fig.tight_layout()
    fig.savefig(args.out, dpi=100)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
