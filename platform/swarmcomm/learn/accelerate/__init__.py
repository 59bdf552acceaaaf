"""Accelerators of the update for the paper's history network, behind `UpdateBackend`.

`stages` reads what a network's modules are and says whether the accelerators implement them
exactly (`supports`); `forward` evaluates such a network with the compiled `tanh` and the
first layer on mostly-zero inputs (`sparse_inputs`); `jacobian` writes out its Jacobian over
whole trajectories, with the wide `products`; `backend` is the update made of them
(`FastBackend`). Nothing here is used for a network `supports` does not accept.
"""
