"""Results and what is read from them.

``response`` (results as plain labelled data, their files and their contract) and ``laos``
(the model-agnostic analysis of oscillatory shear).
"""
