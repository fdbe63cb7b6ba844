"""The paper's experiment on simulated participants: user test, statistics, reproduction."""
