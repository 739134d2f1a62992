"""mammrl's configuration tree, installed as the package ``mammrl.conf`` (see pyproject.toml).

It holds YAML files only: the Hydra config groups and the scene and arm-type files."""
