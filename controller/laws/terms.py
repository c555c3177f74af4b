"""The well's quantities that tuning rules are written in (for the surface-signal laws).

With v the string-top speed and S the surface torque, the travelling waves at the top of
the string (the D'Alembert variables of sec. 2) are

    phi'(t) = (v - S / zeta) / 2   (up-going),      psi'(t) = (v + S / zeta) / 2   (down-going),

zeta = sqrt(I G J) the string's characteristic impedance, and the top boundary condition
(2) with the velocity source (6) reflects them as psi' = -Upsilon phi' + c Omega,
c = c_a / (c_a + zeta).  A top drive commanding Omega = (Upsilon / c) phi' therefore
absorbs every up-going wave (no reflection), which is the idea behind Z-Torque; a torque
feedback Omega = -k S does the same for k = 1 / zeta - 1 / c_a (SoftTorque).

The quantities are the well's own (:class:`rigkit.well.DerivedConstants`: ``impedance``
zeta, ``upsilon``, ``top_transmission`` c, ``static_torque``, ``coulomb_torque``; c_a is
``Well.top_damping_n_m_s``; the first mode :func:`rigkit.well.first_torsional_mode`),
which each law's ``pack`` reads from the well it is given.
"""
