"""The body and its senses: the URDF head, joint control, the localisation expert and the
audio- and visual-label experts. Takes signals, images and poses as arguments; imports
nothing from :mod:`sim`.
"""
