"""The update, by job: `trpo` (the policy step), `value_fit` (the baseline), `advantages`
(GAE), and `backend`, what they ask of the networks and its definition by autograd."""
