"""What a user declares: scenarios (x, uⁱ, θ, f, cⁱ), estimators θ̂⁺ = g(θ̂, x, u¹), the
discretisation of continuous dynamics and the registry of interaction models.
"""
