"""Figures of docs/law.md: python docs/make_law_figures.py"""
import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from saltation import law

u = np.linspace(0.1, 0.6, 300)
fig, ax = plt.subplots(figsize=(5, 3.5))
for c in (0, 0.5, 1, 2, 5, 15):
    ax.plot(u, law.flux(u, c) * 1e3, label=f"δs = {c:g} d")
ax.set_xlabel("u* (m/s)")
ax.set_ylabel("Q (g m$^{-1}$ s$^{-1}$)")
ax.legend()
fig.tight_layout()
fig.savefig("docs/law_flux.png", dpi=120)

rng = np.random.default_rng(0)
covers = np.array([0.0, 0.5, 1.0, 2.0, 4.0, 10.0])
U, C = np.meshgrid(np.linspace(0.2, 0.6, 12), covers)
q = law.flux(U.ravel(), C.ravel())
table = {"ustar": U.ravel(), "cover_dm": C.ravel(), "Q": q * (1 + 0.05 * rng.normal(size=q.size)),
         "sigma_Q": 0.05 * q}
law.plot_fig2(table, law.fit(table)).savefig("docs/law_fig2_synthetic.png", dpi=120)
