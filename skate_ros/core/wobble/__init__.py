"""wobble"""
