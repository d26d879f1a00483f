"""A.2: the action-conditioned video model (``video``) and CEM over any cost, B.5's
pixel cost among them (``cem``)."""
