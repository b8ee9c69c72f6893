"""Learned agents built on top of a classical controller (``"hybrid"`` in their record).

:mod:`agents.hybrid.residual`: residual RL (Silver et al. 2018; Johannink et al. 2019),
an SB3 policy whose bounded action is added to a classical controller's. The layer sits
above :mod:`agents.controllers` and :mod:`agents.learning` (it needs a controller *and*
SB3's machinery, and those two layers do not import each other) and below
:mod:`agents.evaluate`, which loads a trained hybrid through ``SB3Agent``.
"""
