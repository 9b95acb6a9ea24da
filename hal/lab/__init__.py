"""The lab's real backends: the Dynamixel and CiA 402 arms, the USB and file cameras, the person
at the keyboard, and the `serial` and `can` robots built from them."""
