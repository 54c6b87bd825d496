"""The XDSM's VLM aero block: AVL (through OptVL), the phi-theory coefficients, HF surrogates.

``analysis`` (the block, :func:`~daimyo_mdao.components.aero.analysis.aero_analysis`) and
``comp`` (its OpenMDAO component) drive ``wing``, ``airfoil``, ``avl_wing`` and
``avl_worker`` (what runs in the AVL worker process) and fit ``surrogates`` (kriging of
AVL's coefficients), which the emulator evaluates through ``kriging_model``.
"""
