"""Assembled DAIMYO problems and run scripts, installed as ``daimyo_mdao.problems``.

Each module defines ``build_problem()`` and ``main()``; importing one does no work.
"""
