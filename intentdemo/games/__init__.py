"""Step 1 of Algorithm 1 and what is built on it: the complete-information equilibrium over
x̃ = (x, θ), its θ-sensitivity ∂π/∂θ, the learners' policy families πʲ(x; θ̂) and the belief system
z = (x, θ̂, θ*) of player 1's demonstration problem.
"""
