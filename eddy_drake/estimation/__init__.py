"""Identifying the sphere parameters lambda = (r, sigma) from observed motion (Sec. 4, §5.3-5.5).

One concern per module, lower ones first (a module imports only those above it):

- ``data``: the observed samples (``IdentificationData``), the model the losses assume
  (``ModelSpec``: Eq. 19, Eq. 24, Table 1, the bounds of §5.4) and the scaled variables
  z = (r, sigma * 1e-9[, gamma * 1e-5]) the optimisers work in;
- ``kernels``: the compiled (numba) loops of the losses and of a batch's preparation;
- ``losses``: Eqs. 20 and 21 over a prepared batch, the prior of Eq. 25, with gradients and
  Gauss-Newton Hessians w.r.t. z;
- ``information``: the Gauss-Newton information of a batch (§6, excitation);
- ``batch``: Eq. 22, batch identification (projected, damped Gauss-Newton);
- ``online``: Eq. 23, one projected (momentum) gradient step per control period;
- ``buffers``: the estimator's sample buffer, one array a Drake Context can hold.
"""
