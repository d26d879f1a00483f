# Every preset's tables notebook reads that preset's records; nothing to set.
