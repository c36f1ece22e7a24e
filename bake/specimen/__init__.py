"""specimen"""
