"""The edges of packtherm: CAN sources, DBC decoding by a signal map, CAN and CSV logs."""
