"""The shipped experiment configs (package data ``intentdemo.configs``): run one by name with
``intentdemo run NAME``, list them with ``intentdemo configs``, copy one with ``intentdemo init``."""
