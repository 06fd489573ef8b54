"""Job modes that wire the stages: a clip's frames, data sets, shards, Ray."""
