"""The station's MAVLink links: the network of vehicle links, what is received and refused,
commands and parameters, signing set-up."""
