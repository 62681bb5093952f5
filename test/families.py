"""The PIC and WIC families by name, for tests parametrised over method names."""

from shaped_cmd_ros.commands.pic import FAMILY as PIC
from shaped_cmd_ros.commands.wic import FAMILY as WIC

FAMILY = {PIC.name: PIC, WIC.name: WIC}
