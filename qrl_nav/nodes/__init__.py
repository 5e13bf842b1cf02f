# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
