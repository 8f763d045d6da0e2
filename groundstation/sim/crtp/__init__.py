"""The Crazyflie's CRTP services as the firmware implements them, byte for byte
(shared/docs/crtp-fake-crazyflie.md): log, param, link, platform, memory."""
