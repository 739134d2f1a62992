# @package _global_
# The default: conf/config.yaml's values as they are, tuned so that training fits a 2-core CPU
# (30 minutes of wall time; docs/tuning.md records what was tried and measured). This file
# changes nothing; it exists so that preset=fast names the defaults.
