# Broken mission: bytes that are not UTF-8 text.
# expect: 4:11: the file is not UTF-8 text (byte 0xff)
steps:
  - land: ÿ
