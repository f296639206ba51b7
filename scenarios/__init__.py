"""The shipped scenarios (``intentdemo.scenarios``): one file per game, selected by name in a
config (``scenario: lunar_lander``); ``intentdemo scenarios`` lists them."""
