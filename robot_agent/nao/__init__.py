"""NAO humanoid: hierarchical CBR-neural case adaptation on Kalman ball tracking (paper 2).

Pure core (no torch, no zenoh, no field_server at import time):

* :mod:`.config` - ``nao.toml``: levels, qualitative features, MLP settings;
* :mod:`.features` - the case's situation and its qualitative features;
* :mod:`.memory` - the hierarchical case memory (Role / Skill / Behaviors / Primitives);
* :mod:`.rules` - IF-THEN adaptation rules as data (``rules.toml``), the rule adapter,
  the rule-to-number mapping;
* :mod:`.hierarchy` - top-down retrieval and adaptation;
* :mod:`.truth` - ground truth of the convention levels;
* :mod:`.store` - memory files with their weights;
* :mod:`.controller` - the agent's NAO controller.

Heavy or offline parts, imported only where used: :mod:`.neural` (torch MLPs),
:mod:`.oracle` and :mod:`.experiment` (they drive ``field_server``'s physics).
"""
