"""The names of the pedestrian predictions the robot stack's MPC barrier can use.

``constant_velocity``: each person's measured velocity; ``social_force``: the line fitted to
a social-force rollout in which people avoid each other and the walls but are not assumed to
avoid Digit; ``social_force_avoiding``: the same rollout with Digit repelling them too
(crowdsim/prediction.py). Kept apart from that module so the stack imports the names without
the social force model.
"""

PREDICTION_MODELS = ("constant_velocity", "social_force", "social_force_avoiding")
