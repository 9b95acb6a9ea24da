"""What the serial servo buses (Dynamixel, Feetech) share: the typed errors of the line, the
request/retry engine of a host client, seeded line faults, and an emulator's pty serving loop.

Each protocol package brings its own packets and decoder; this package knows no protocol.
"""
