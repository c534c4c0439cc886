"""dexgrip.cli: the ``dexgrip`` command, the only layer with entry points (see ``main``).

The layers below (training, backends, ...) and the slower third-party modules (python-can,
tqdm, imageio, ray) are imported inside the commands, not at the top of these modules: each
command loads what it uses and ``dexgrip --help`` stays fast (importing every layer at once
took about 3 s more than ``import dexgrip.cli.main``, measured on two busy cores).
"""
