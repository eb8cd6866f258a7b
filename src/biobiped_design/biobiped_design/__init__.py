"""Design studies, dimensioning and the Monte Carlo on the study's pipeline."""
