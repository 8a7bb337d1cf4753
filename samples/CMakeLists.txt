# SPDX-License-Identifier: MIT
# Samples built with the project (samples/embed is built against the installed package by scripts/test.sh).
