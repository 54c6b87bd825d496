"""The XDSM's flight blocks: the reality emulator, the controller, disturbances and tuning.

``emulator`` flies ``plant`` (the rigid body with an aerodynamic model) under
``controller`` (the cascaded feedback linearisation) with ``disturbances``, on the
references resampled by ``reference_grid``; ``emulator_types`` holds its settings and
results, ``emulator_comp`` the OpenMDAO component, ``tuning`` the FCP subproblem and
``failures`` the failure taxonomy.
"""
