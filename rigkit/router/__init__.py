"""``stickslip-router``: the rig's Zenoh router, and the roles it enforces."""
