"""localizer: Monte Carlo localization of a 2D laser robot in a known occupancy-grid map."""
