"""The tail-sitter blocks of the paper's XDSM, one module per block.

Installed as ``daimyo_mdao.components`` (see ``pyproject.toml``).
"""
