import sys

from mammrl.bench import main
from mammrl.cli import command

sys.exit(command(main)())
