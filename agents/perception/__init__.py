"""What the learned agents (transfuser, diffusiondrive, diffe2e) share: feature and target builders, the
TinyFuser perception trunk and decoder, the auxiliary perception losses and the `LearnedAgent` base.

Importing this package imports neither torch nor the builders' dependencies; import the modules."""
