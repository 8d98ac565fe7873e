"""No switch: Monaghan's viscosity with one alpha everywhere (toystar/physics/sph.py,
``VISCOSITY``)."""

from toystar.effects.switches.base import Switch


class NoSwitch(Switch):
    name = "none"
    help = "'none': no switch"


SWITCH = NoSwitch
