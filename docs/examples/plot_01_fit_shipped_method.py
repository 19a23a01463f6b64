"""
Fit a shipped method
====================

Generate demonstrations of the three-mass spring-damper chain ``sys1`` whose third force weight varies in
time (profile ``theta_m1``), fit TTD-IOC and the constant-weight spIOC, and score both on held-out
demonstrations with the paper's validation error (RMSE of states and inputs, in their units).
"""

import numpy as np

import iocbench

train = iocbench.generate_demos("sys1", "theta_m1", Ts=0.1, N=30, count=4, seed=0)
test = iocbench.generate_demos("sys1", "theta_m1", Ts=0.1, N=30, count=2, seed=1)
print("states", train.x.shape, "inputs", train.u.shape, "true weights", train.theta.shape)

# %%
# Fit: hyperparameters are keyword arguments (``iocbench methods ttd-ioc`` lists them).
ttd = iocbench.fit("ttd-ioc", "sys1", train, E=2)
spioc = iocbench.fit("spioc", "sys1", train)
for est in (ttd, spioc):
    s = iocbench.score(est, test)
    print(f"{est.name:8s} test error {s['error']:.2e}, max weight error {s['weight_error']['max']:.2e}")

# %%
# The estimated weights against the truth: ``theta(t)`` returns Theta_hat(t), shape (len(t), q).
t = np.linspace(0.0, 2.9, 60)
k = ttd.weight_names_.index("f3")
print("f3 at t = 0, 1, 2 s:", np.round(ttd.theta([0.0, 1.0, 2.0])[:, k], 4))
fig = iocbench.plot_fit(ttd, test, demo=0)
