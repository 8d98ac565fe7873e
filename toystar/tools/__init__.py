"""The commands built on runs: the accuracy-cost study, the email bundle, the movie, the
relaxation and the course's initial conditions."""
