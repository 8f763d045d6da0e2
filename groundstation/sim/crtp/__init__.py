"""The Crazyflie's CRTP services as the firmware implements them, byte for byte
(docs/fake-crazyflie.md, CRTP services): log, param, link, platform, memory."""
